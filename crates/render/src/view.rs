//! One camera on the robot: MuJoCo's offscreen renderer over EGL (a software Mesa where there is
//! no GPU), a camera that follows the base from the front-left, and a checker floor drawn as
//! decoration so a walking robot is seen to move against the ground.
use crate::replay::Pose;
use crate::{RenderError, RenderOptions};
use anybipe_eval::estimator::PoseSlots;
use anybipe_sim::RobotModel;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use std::sync::Arc;

/// Side of a floor tile (m) and how many tiles the floor shows around the robot.
const TILE: f64 = 0.5;
const TILES_EACH_WAY: i64 = 10;
/// Room for the dark half of the tiles.
const USER_GEOMS: u32 = ((2 * TILES_EACH_WAY + 1) * (2 * TILES_EACH_WAY + 1) / 2 + 1) as u32;

/// The renderer and a kinematic copy of the robot.
pub struct View {
    renderer: MjRenderer,
    data: MjData<Arc<MjModel>>,
    slots: PoseSlots,
    floor: bool,
}

impl View {
    /// A view of `robot` in `model` (its world); `floor` draws the checker (flat ground only).
    pub fn new(
        robot: &RobotModel,
        model: Arc<MjModel>,
        floor: bool,
        opts: &RenderOptions,
    ) -> Result<Self, RenderError> {
        let mut m = (*model).clone();
        // SAFETY: plain numbers of the visual options, read by the renderer only.
        unsafe {
            let vis = &mut m.ffi_mut().vis;
            vis.global.offwidth = vis.global.offwidth.max(opts.width as i32);
            vis.global.offheight = vis.global.offheight.max(opts.height as i32);
            // A bright headlight: models made for training often bring no lights of their own.
            vis.headlight.ambient = [0.45, 0.45, 0.45];
            vis.headlight.diffuse = [0.65, 0.65, 0.65];
            vis.headlight.specular = [0.15, 0.15, 0.15];
        }
        m.geom_rgba_mut()[robot.ground_geom] = [0.80, 0.82, 0.84, 1.0];
        let model = Arc::new(m);
        let mut camera = MjvCamera::new_tracking(robot.base_body);
        let size = robot.robot.nominal_base_height.max(0.3);
        camera.distance = (3.6 * size).clamp(1.5, 8.0);
        camera.azimuth = 135.0;
        camera.elevation = -14.0;
        let renderer = MjRenderer::builder()
            .width(opts.width)
            .height(opts.height)
            .num_visual_user_geom(USER_GEOMS)
            .camera(camera)
            .build(&model)
            .map_err(|e| RenderError::Gl {
                message: e.to_string(),
            })?;
        Ok(Self {
            renderer,
            data: MjData::new(model),
            slots: PoseSlots::of(robot),
            floor,
        })
    }

    /// Draws the robot in `pose`; the frame's RGB rows, top to bottom.
    pub fn draw(&mut self, pose: &Pose) -> Result<&[u8], RenderError> {
        self.slots.write(
            self.data.qpos_mut(),
            pose.base_pos,
            pose.base_quat,
            &pose.joints,
        );
        // Positions, and the subtree centres of mass the tracking camera looks at.
        self.data.forward_kinematics();
        if self.floor {
            self.lay_floor(pose.base_pos);
        }
        let gl = |e: mujoco_rs::renderer::RendererError| RenderError::Gl {
            message: e.to_string(),
        };
        self.renderer.sync_data(&mut self.data).map_err(gl)?;
        self.renderer.render().map_err(gl)?;
        Ok(self.renderer.rgb_flat().expect("rgb rendering is on"))
    }

    /// The dark tiles of a checker around `centre`, fixed to the world (they stay while the robot
    /// walks over them).
    fn lay_floor(&mut self, centre: [f64; 3]) {
        let scene = self.renderer.user_scene_mut();
        scene.clear_geom();
        let (ci, cj) = (
            (centre[0] / TILE).floor() as i64,
            (centre[1] / TILE).floor() as i64,
        );
        for i in ci - TILES_EACH_WAY..=ci + TILES_EACH_WAY {
            for j in cj - TILES_EACH_WAY..=cj + TILES_EACH_WAY {
                if (i + j).rem_euclid(2) != 0 {
                    continue;
                }
                let pos = [(i as f64 + 0.5) * TILE, (j as f64 + 0.5) * TILE, 0.0005];
                // SAFETY: a decoration geom (no model element), within the capacity set above.
                let _ = unsafe {
                    scene.try_create_geom(
                        MjtGeom::mjGEOM_BOX,
                        Some([TILE / 2.0, TILE / 2.0, 0.0005]),
                        Some(pos),
                        None,
                        Some([0.55, 0.58, 0.62, 1.0]),
                    )
                };
            }
        }
    }
}
