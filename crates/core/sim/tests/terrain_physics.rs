//! The height field MuJoCo collides with is the one the env looks heights up in: a ball dropped on
//! flat patches of every terrain type comes to rest at `Terrain::height_at`.
use anybipe_sim::Terrain;
use anybipe_sim::config::{TerrainConfig, TerrainKind, TerrainProportions};
use mujoco_rs::prelude::*;

const BALL: &str = r#"<mujoco><option timestep="0.005"/><worldbody>
<body name="ball" pos="0 0 1"><freejoint/><geom type="sphere" size="0.05" mass="1"/></body>
</worldbody></mujoco>"#;

#[test]
fn a_ball_rests_at_the_looked_up_height() {
    let cfg = TerrainConfig {
        kind: TerrainKind::Grid,
        num_levels: 3,
        num_cols: 6,
        tile_size: 4.0,
        border_size: 1.0,
        proportions: TerrainProportions {
            flat: 0.0,
            rough: 0.0,
            smooth_slope: 0.0,
            rough_slope: 0.0,
            stairs_up: 1.0,
            stairs_down: 1.0,
            obstacles: 1.0,
        },
        ..TerrainConfig::default()
    };
    let terrain = Terrain::new(&cfg);
    let mut spec = MjSpec::from_xml_string(BALL).unwrap();
    terrain.add_to_spec(&mut spec, 1.0);
    let model = spec.compile().unwrap();
    let mut data = MjData::new(&model);
    let mut checked = 0;
    let mut rng = anybipe_rng::Rng::new(3, 0);
    while checked < 25 {
        let x = rng.uniform(1.2, 12.8) as f64;
        let y = rng.uniform(1.2, 24.8) as f64;
        // Only flat patches: the ball's contact point must be where the height is looked up.
        let h = terrain.height_at(x, y);
        let flat = (0..16).all(|k| {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            (terrain.height_at(x + 0.12 * a.cos(), y + 0.12 * a.sin()) - h).abs() < 1e-4
        });
        if !flat {
            continue;
        }
        data.reset();
        data.qpos_mut()[..3].copy_from_slice(&[x, y, h + 0.2]);
        for _ in 0..300 {
            data.step();
        }
        let z = data.qpos()[2];
        assert!(
            (z - 0.05 - h).abs() < 0.01,
            "at ({x:.2}, {y:.2}) the ball rests at {:.3}, terrain says {h:.3}",
            z - 0.05
        );
        if h.abs() > 0.02 {
            checked += 1;
        }
    }
}
