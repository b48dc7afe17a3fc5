//! Terrains: a plane, or a MuJoCo height field laid out as a grid of difficulty levels (rows along x)
//! by terrain types (columns along y), with legged_gym's curriculum. Heights are kept here too, so
//! height samples and feet heights are looked up without ray casts.
use crate::config::{TerrainConfig, TerrainKind};
use crate::model::GROUND_GEOM;
use anybipe_rng::Rng;
use mujoco_rs::prelude::*;

/// The kinds of tile, in the order of `TerrainProportions`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileType {
    Flat,
    Rough,
    SmoothSlope,
    RoughSlope,
    StairsUp,
    StairsDown,
    Obstacles,
}

impl TileType {
    /// Lower-case name used in logs.
    pub fn name(self) -> &'static str {
        match self {
            TileType::Flat => "flat",
            TileType::Rough => "rough",
            TileType::SmoothSlope => "smooth_slope",
            TileType::RoughSlope => "rough_slope",
            TileType::StairsUp => "stairs_up",
            TileType::StairsDown => "stairs_down",
            TileType::Obstacles => "obstacles",
        }
    }
}

/// Height-field geometry and the tile layout.
#[derive(Debug, Clone)]
pub struct Terrain {
    kind: TerrainKind,
    /// Cell size (m) and its inverse.
    scale: f64,
    inv_scale: f64,
    /// Last sample index at which a cell starts, per axis (lookups beyond it read 0).
    last_x: f32,
    last_y: f32,
    /// Samples along x and y.
    nx: usize,
    ny: usize,
    /// Heights (m), row-major with rows along y: `h[iy * nx + ix]` at world (ix*scale, iy*scale).
    heights: Vec<f32>,
    /// Centre of tile (level, column), world frame; z is the ground height there.
    origins: Vec<[f64; 3]>,
    /// Type of each column.
    pub column_types: Vec<TileType>,
    pub num_levels: usize,
    pub num_cols: usize,
    pub tile_size: f64,
}

impl Terrain {
    /// Generates the terrain of `cfg` (deterministic in `cfg.seed`).
    pub fn new(cfg: &TerrainConfig) -> Self {
        match cfg.kind {
            TerrainKind::Flat => Self {
                kind: TerrainKind::Flat,
                scale: 1.0,
                inv_scale: 1.0,
                last_x: 0.0,
                last_y: 0.0,
                nx: 0,
                ny: 0,
                heights: Vec::new(),
                origins: vec![[0.0; 3]],
                column_types: vec![TileType::Flat],
                num_levels: 1,
                num_cols: 1,
                tile_size: cfg.tile_size,
            },
            TerrainKind::Grid => Self::grid(cfg),
        }
    }

    fn grid(cfg: &TerrainConfig) -> Self {
        let h = cfg.horizontal_scale;
        let cpt = (cfg.tile_size / h).round() as usize;
        let border = (cfg.border_size / h).round() as usize;
        let nx = cfg.num_levels * cpt + 2 * border + 1;
        let ny = cfg.num_cols * cpt + 2 * border + 1;
        let mut heights = vec![0.0f32; nx * ny];
        let p = &cfg.proportions;
        let shares = [
            p.flat,
            p.rough,
            p.smooth_slope,
            p.rough_slope,
            p.stairs_up,
            p.stairs_down,
            p.obstacles,
        ];
        let total: f64 = shares.iter().sum();
        let types = [
            TileType::Flat,
            TileType::Rough,
            TileType::SmoothSlope,
            TileType::RoughSlope,
            TileType::StairsUp,
            TileType::StairsDown,
            TileType::Obstacles,
        ];
        let column_types: Vec<TileType> = (0..cfg.num_cols)
            .map(|c| {
                let choice = (c as f64 + 0.5) / cfg.num_cols as f64 * total;
                let mut acc = 0.0;
                for (t, s) in types.iter().zip(shares) {
                    acc += s;
                    if choice < acc {
                        return *t;
                    }
                }
                *types
                    .iter()
                    .zip(shares)
                    .rev()
                    .find(|(_, s)| *s > 0.0)
                    .map(|(t, _)| t)
                    .expect("positive share")
            })
            .collect();
        let mut rng = Rng::new(cfg.seed, 0x7e44a1);
        let mut origins = Vec::with_capacity(cfg.num_levels * cfg.num_cols);
        for level in 0..cfg.num_levels {
            let difficulty = level as f64 / cfg.num_levels as f64;
            for (col, &ty) in column_types.iter().enumerate() {
                let tile = tile_heights(ty, difficulty, cpt, h, col, &mut rng);
                let x0 = border + level * cpt;
                let y0 = border + col * cpt;
                for v in 0..=cpt {
                    for u in 0..=cpt {
                        heights[(y0 + v) * nx + x0 + u] = tile[v * (cpt + 1) + u];
                    }
                }
                let cx = (x0 as f64 + cpt as f64 / 2.0) * h;
                let cy = (y0 as f64 + cpt as f64 / 2.0) * h;
                origins.push([cx, cy, 0.0]);
            }
        }
        let mut terrain = Self {
            kind: TerrainKind::Grid,
            scale: h,
            inv_scale: 1.0 / h,
            last_x: (nx - 1) as f32,
            last_y: (ny - 1) as f32,
            nx,
            ny,
            heights,
            origins,
            column_types,
            num_levels: cfg.num_levels,
            num_cols: cfg.num_cols,
            tile_size: cfg.tile_size,
        };
        for i in 0..terrain.origins.len() {
            let [x, y, _] = terrain.origins[i];
            terrain.origins[i][2] = terrain.height_at(x, y);
        }
        terrain
    }

    /// Whether the ground is a height field.
    pub fn is_grid(&self) -> bool {
        self.kind == TerrainKind::Grid
    }

    /// Centre of tile (level, column); the single origin on flat ground.
    pub fn origin(&self, level: usize, col: usize) -> [f64; 3] {
        if self.kind == TerrainKind::Flat {
            return self.origins[0];
        }
        self.origins[level.min(self.num_levels - 1) * self.num_cols + col.min(self.num_cols - 1)]
    }

    /// Ground height (m) at world (x, y), bilinear between samples; 0 off the grid and on a plane.
    #[inline]
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        if self.kind == TerrainKind::Flat {
            return 0.0;
        }
        self.height_at_grid((x * self.inv_scale) as f32, (y * self.inv_scale) as f32) as f64
    }

    /// Bilinear height at grid coordinates (in samples); 0 outside the grid.
    #[inline(always)]
    fn height_at_grid(&self, fx: f32, fy: f32) -> f32 {
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.last_x && fy < self.last_y) {
            return 0.0;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        let (tx, ty) = (fx - ix as f32, fy - iy as f32);
        let i = iy * self.nx + ix;
        // One bounds check for the four corners.
        let h = &self.heights[i..i + self.nx + 2];
        let h0 = h[0] + (h[1] - h[0]) * tx;
        let h1 = h[self.nx] + (h[self.nx + 1] - h[self.nx]) * tx;
        h0 + (h1 - h0) * ty
    }

    /// Heights at a grid of points given in a frame at (x, y) rotated by `yaw` (the base's yaw
    /// frame), row by row of `xs`: `out[i * ys.len() + j]` is the height at offset (xs[i], ys[j]).
    /// The points form a rotated regular grid, so they are stepped in grid coordinates (f32, like
    /// the lookups) instead of each being transformed from world coordinates.
    pub fn sample_grid(&self, x: f64, y: f64, yaw: f64, xs: &[f64], ys: &[f64], out: &mut [f32]) {
        if self.kind == TerrainKind::Flat {
            out.fill(0.0);
            return;
        }
        let (s, c) = yaw.sin_cos();
        let k = self.inv_scale;
        let (ck, sk) = ((c * k) as f32, (s * k) as f32);
        for (row, &px) in out.chunks_mut(ys.len().max(1)).zip(xs) {
            let ax = ((x + c * px) * k) as f32;
            let ay = ((y + s * px) * k) as f32;
            for (o, &py) in row.iter_mut().zip(ys) {
                let py = py as f32;
                *o = self.height_at_grid(ax - sk * py, ay + ck * py);
            }
        }
    }

    /// Highest ground within `radius` of (x, y), on a coarse ring of samples (for spawning).
    pub fn max_height_near(&self, x: f64, y: f64, radius: f64) -> f64 {
        let mut best = self.height_at(x, y);
        for k in 0..16 {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            for r in [radius * 0.5, radius] {
                best = best.max(self.height_at(x + r * a.cos(), y + r * a.sin()));
            }
        }
        best
    }

    /// Adds the ground geom (plane or height field) to `spec`.
    pub fn add_to_spec(&self, spec: &mut MjSpec, friction: f64) {
        match self.kind {
            TerrainKind::Flat => {
                let g = spec
                    .world_body_mut()
                    .add_geom()
                    .with_type(MjtGeomBase::mjGEOM_PLANE)
                    .with_size([0.0, 0.0, 0.05]);
                g.set_name(GROUND_GEOM).expect("fresh name");
                g.friction_mut()[0] = friction;
                g.set_contype(ALL_CONTACT_BITS);
                g.set_conaffinity(ALL_CONTACT_BITS);
            }
            TerrainKind::Grid => {
                let (lo, hi) = self
                    .heights
                    .iter()
                    .fold((f32::MAX, f32::MIN), |(a, b), &h| (a.min(h), b.max(h)));
                let span = (hi - lo).max(1e-3);
                let normalised: Vec<f32> = self.heights.iter().map(|&h| (h - lo) / span).collect();
                let sx = (self.nx - 1) as f64 * self.scale / 2.0;
                let sy = (self.ny - 1) as f64 * self.scale / 2.0;
                let hf = spec.add_hfield();
                hf.set_name("anybipe_terrain").expect("fresh name");
                hf.set_nrow(self.ny as i32);
                hf.set_ncol(self.nx as i32);
                hf.size_mut().copy_from_slice(&[sx, sy, span as f64, 1.0]);
                hf.set_userdata(&normalised);
                let g = spec
                    .world_body_mut()
                    .add_geom()
                    .with_type(MjtGeomBase::mjGEOM_HFIELD)
                    .with_hfieldname("anybipe_terrain");
                g.set_name(GROUND_GEOM).expect("fresh name");
                g.pos_mut().copy_from_slice(&[sx, sy, lo as f64]);
                g.friction_mut()[0] = friction;
                g.set_contype(ALL_CONTACT_BITS);
                g.set_conaffinity(ALL_CONTACT_BITS);
            }
        }
    }
}

/// Every contact bit on the ground, as vendors' own floors do (Menagerie's Cassie: `conaffinity
/// 15`): a robot whose legs use other bits than MuJoCo's default 1 (to keep its legs from touching
/// each other) still stands on it. Geoms with no bits (visuals) still never touch it, and every
/// shipped robot's collision geoms carry bit 1, so their contacts are the ones they always had.
const ALL_CONTACT_BITS: i32 = i32::MAX;

/// Heights of one tile, (cpt+1)^2 samples, row-major with rows along y.
fn tile_heights(ty: TileType, d: f64, cpt: usize, h: f64, col: usize, rng: &mut Rng) -> Vec<f32> {
    let n = cpt + 1;
    let half = cpt as f64 * h / 2.0;
    let platform = 1.5f64.min(half * 0.5);
    let mut out = vec![0.0f32; n * n];
    // Inf-norm distance from the tile centre (m), for pyramids.
    let ring = |u: usize, v: usize| ((u as f64 * h - half).abs()).max((v as f64 * h - half).abs());
    match ty {
        TileType::Flat => {}
        TileType::Rough => add_noise(&mut out, n, h, 0.02 + 0.06 * d, rng),
        TileType::SmoothSlope | TileType::RoughSlope => {
            let slope = 0.4 * d * if col.is_multiple_of(2) { 1.0 } else { -1.0 };
            for v in 0..n {
                for u in 0..n {
                    out[v * n + u] = (slope * (half - ring(u, v).max(platform))) as f32;
                }
            }
            if ty == TileType::RoughSlope {
                add_noise(&mut out, n, h, 0.05, rng);
            }
        }
        TileType::StairsUp | TileType::StairsDown => {
            let step_width = 0.31;
            let step_height = 0.05 + 0.18 * d;
            // Up: the centre is a pit and walking out climbs; down: the centre is the top.
            let sign = if ty == TileType::StairsDown {
                1.0
            } else {
                -1.0
            };
            for v in 0..n {
                for u in 0..n {
                    let steps = ((half - ring(u, v).max(platform)) / step_width)
                        .floor()
                        .max(0.0);
                    out[v * n + u] = (sign * step_height * steps) as f32;
                }
            }
        }
        TileType::Obstacles => {
            let height = 0.05 + 0.2 * d;
            for _ in 0..20 {
                let w = rng.uniform(1.0, 2.0) as f64;
                let l = rng.uniform(1.0, 2.0) as f64;
                let x = rng.uniform(0.0, (2.0 * half - w) as f32) as f64;
                let y = rng.uniform(0.0, (2.0 * half - l) as f32) as f64;
                let z = [-height, -height / 2.0, height / 2.0, height][rng.below(4)];
                for v in 0..n {
                    for u in 0..n {
                        let (px, py) = (u as f64 * h, v as f64 * h);
                        let on_platform =
                            (px - half).abs() < platform && (py - half).abs() < platform;
                        if px >= x && px < x + w && py >= y && py < y + l && !on_platform {
                            out[v * n + u] = z as f32;
                        }
                    }
                }
            }
        }
    }
    out
}

/// Adds uniform noise of amplitude `amp` on a 0.2 m lattice, bilinearly interpolated.
fn add_noise(out: &mut [f32], n: usize, h: f64, amp: f64, rng: &mut Rng) {
    let coarse = (0.2 / h).round().max(1.0) as usize;
    let m = n / coarse + 2;
    let lattice: Vec<f32> = (0..m * m)
        .map(|_| (rng.symmetric() as f64 * amp) as f32)
        .collect();
    for v in 0..n {
        for u in 0..n {
            let (fu, fv) = (u as f32 / coarse as f32, v as f32 / coarse as f32);
            let (iu, iv) = (fu as usize, fv as usize);
            let (tu, tv) = (fu - iu as f32, fv - iv as f32);
            let at = |a: usize, b: usize| lattice[b * m + a];
            let top = at(iu, iv) * (1.0 - tu) + at(iu + 1, iv) * tu;
            let bottom = at(iu, iv + 1) * (1.0 - tu) + at(iu + 1, iv + 1) * tu;
            out[v * n + u] += top * (1.0 - tv) + bottom * tv;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn grid_cfg() -> TerrainConfig {
        TerrainConfig {
            kind: TerrainKind::Grid,
            num_levels: 4,
            num_cols: 7,
            tile_size: 4.0,
            border_size: 2.0,
            ..TerrainConfig::default()
        }
    }

    #[test]
    fn harder_levels_are_rougher() {
        let mut cfg = grid_cfg();
        cfg.proportions = crate::config::TerrainProportions {
            stairs_up: 1.0,
            flat: 0.0,
            rough: 0.0,
            smooth_slope: 0.0,
            rough_slope: 0.0,
            stairs_down: 0.0,
            obstacles: 0.0,
        };
        let t = Terrain::new(&cfg);
        let spread = |level: usize| {
            let [x, y, _] = t.origin(level, 0);
            let hs: Vec<f64> = (0..20)
                .map(|k| t.height_at(x + k as f64 * 0.1, y))
                .collect();
            hs.iter().cloned().fold(f64::MIN, f64::max)
                - hs.iter().cloned().fold(f64::MAX, f64::min)
        };
        assert!(
            spread(3) > spread(0),
            "level 3 spread {} vs level 0 {}",
            spread(3),
            spread(0)
        );
        assert!(t.column_types.iter().all(|c| *c == TileType::StairsUp));
    }

    #[test]
    fn columns_follow_proportions() {
        let t = Terrain::new(&TerrainConfig {
            num_cols: 20,
            ..grid_cfg()
        });
        let count = |ty| t.column_types.iter().filter(|c| **c == ty).count();
        assert_eq!(count(TileType::SmoothSlope), 2);
        assert_eq!(count(TileType::RoughSlope), 2);
        assert_eq!(count(TileType::StairsUp), 7);
        assert_eq!(count(TileType::StairsDown), 5);
        assert_eq!(count(TileType::Obstacles), 4);
    }

    proptest! {
        #[test]
        fn sample_grid_matches_pointwise_lookups(x in 0.0f64..30.0, y in 0.0f64..40.0, yaw in -4.0f64..4.0) {
            let t = Terrain::new(&grid_cfg());
            let xs: Vec<f64> = (0..17).map(|i| -0.8 + 0.1 * i as f64).collect();
            let ys: Vec<f64> = (0..11).map(|j| -0.5 + 0.1 * j as f64).collect();
            let mut out = vec![0.0f32; xs.len() * ys.len()];
            t.sample_grid(x, y, yaw, &xs, &ys, &mut out);
            let (s, c) = yaw.sin_cos();
            for (i, px) in xs.iter().enumerate() {
                for (j, py) in ys.iter().enumerate() {
                    let z = t.height_at(x + c * px - s * py, y + s * px + c * py);
                    // Same lookup, grid coordinates rounded differently: at most a 1e-4-sample shift.
                    prop_assert!((out[i * ys.len() + j] as f64 - z).abs() < 2e-3, "{} vs {}", out[i * ys.len() + j], z);
                }
            }
        }

        #[test]
        fn bilinear_lookup_stays_within_neighbour_samples(x in -3.0f64..30.0, y in -3.0f64..40.0) {
            let t = Terrain::new(&grid_cfg());
            let z = t.height_at(x, y);
            let (ix, iy) = ((x / t.scale).floor(), (y / t.scale).floor());
            if ix >= 0.0 && iy >= 0.0 && (ix as usize) < t.nx - 1 && (iy as usize) < t.ny - 1 {
                let (ix, iy) = (ix as usize, iy as usize);
                let c = [t.heights[iy * t.nx + ix], t.heights[iy * t.nx + ix + 1], t.heights[(iy + 1) * t.nx + ix], t.heights[(iy + 1) * t.nx + ix + 1]];
                let lo = c.iter().cloned().fold(f32::MAX, f32::min) as f64 - 1e-6;
                let hi = c.iter().cloned().fold(f32::MIN, f32::max) as f64 + 1e-6;
                prop_assert!(z >= lo && z <= hi);
            } else {
                prop_assert_eq!(z, 0.0);
            }
        }
    }
}
