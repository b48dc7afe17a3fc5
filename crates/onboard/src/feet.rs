//! Feet as their collision geoms make them: a point foot (one sphere, or a capsule rolling on a
//! point) asks for a gait that keeps stepping, a flat foot (boxes, meshes, several geoms spread
//! along the sole) can stand and should stay flat. The same rule picks a robot's generic
//! reference reward when its robot file does not say (`foot_shape`).
use anybipe_sim::config::FootShape;
use mujoco_rs::prelude::*;

/// A sole shorter than this along its longest side (m) is a point.
const POINT_FOOT_SPAN: f64 = 0.06;

/// Point when every foot's collision geoms are spheres, or together span less than
/// [`POINT_FOOT_SPAN`] (their local bounding boxes, in the foot's frame); flat otherwise.
pub fn foot_shape_of(m: &MjModel, feet: &[usize]) -> FootShape {
    let point = feet.iter().all(|&f| {
        let geoms: Vec<usize> = (0..m.ffi().ngeom as usize)
            .filter(|&g| {
                m.geom_bodyid()[g] as usize == f
                    && (m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0)
            })
            .collect();
        let spheres = geoms
            .iter()
            .all(|&g| m.geom_type()[g] == MjtGeomBase::mjGEOM_SPHERE);
        (spheres && geoms.len() == 1) || span(m, &geoms) < POINT_FOOT_SPAN
    });
    if point {
        FootShape::Point
    } else {
        FootShape::Flat
    }
}

/// The longest horizontal side of the box around `geoms`, in the frame of their body: each geom's
/// bounding box turned by its orientation in the body. Good enough to tell a ball from a sole.
fn span(m: &MjModel, geoms: &[usize]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &g in geoms {
        let (q, pos, aabb) = (m.geom_quat()[g], m.geom_pos()[g], m.geom_aabb()[g]);
        for corner in 0..8 {
            let local: [f64; 3] = std::array::from_fn(|k| {
                let sign = if corner >> k & 1 == 1 { 1.0 } else { -1.0 };
                aabb[k] + sign * aabb[3 + k]
            });
            let p = anybipe_sim::math::quat_rotate(q, local);
            for i in 0..3 {
                lo[i] = lo[i].min(pos[i] + p[i]);
                hi[i] = hi[i].max(pos[i] + p[i]);
            }
        }
    }
    (0..2).map(|i| hi[i] - lo[i]).fold(0.0, f64::max).max(0.0)
}

/// The lowest world height of geom `g` (its bounding box turned into the world; exact for boxes
/// and spheres, a little low for tilted capsules).
pub fn lowest_point(m: &MjModel, d: &MjData<&MjModel>, g: usize) -> f64 {
    let x = d.geom_xpos()[g];
    let r = d.geom_xmat()[g];
    let aabb = m.geom_aabb()[g];
    let centre: f64 = x[2] + (0..3).map(|k| r[6 + k] * aabb[k]).sum::<f64>();
    let half: f64 = (0..3).map(|k| (r[6 + k] * aabb[3 + k]).abs()).sum();
    if m.geom_type()[g] == MjtGeomBase::mjGEOM_SPHERE {
        x[2] - m.geom_size()[g][0]
    } else {
        centre - half
    }
}

/// The foot shape of a robot file: its `foot_shape` key, else what its feet's geoms say.
pub fn robot_foot_shape(robot: &anybipe_sim::RobotConfig) -> anybipe_sim::Result<FootShape> {
    if let Some(shape) = robot.foot_shape {
        return Ok(shape);
    }
    let path = robot.model_path();
    let model = MjSpec::from_xml(&path)
        .and_then(|mut s| s.compile())
        .map_err(|e| anybipe_sim::SimError::Model {
            path: path.clone(),
            message: e.to_string(),
        })?;
    let feet = robot
        .feet
        .iter()
        .map(|f| {
            model.name_to_id(MjtObjBase::mjOBJ_BODY, f).ok_or_else(|| {
                anybipe_sim::SimError::invalid(
                    &robot.path,
                    "feet",
                    format!("no body `{f}` in {}", path.display()),
                )
            })
        })
        .collect::<anybipe_sim::Result<Vec<_>>>()?;
    Ok(foot_shape_of(&model, &feet))
}
