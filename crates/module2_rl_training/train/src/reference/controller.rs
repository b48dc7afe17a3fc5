//! A classic controller written against the trait: PD stand-and-balance. Joints hold the default
//! pose; leg joints whose axis tilts with the base step the foot under the falling side (tilt,
//! tilt rate and base velocity feedback), a crude capture-point rule that needs no model.
use super::ReferencePolicy;
use crate::error::TrainError;
use anybipe_sim::LocomotionEnv;

/// Gains of the balance feedback (rad per rad, rad per rad/s, rad per m/s).
pub struct PdBalance {
    pub k_tilt: f32,
    pub k_rate: f32,
    pub k_vel: f32,
    /// Per joint: the axis (x, y) components, or zero for joints that do not balance (knees, ankles).
    axes: Vec<[f32; 2]>,
    scale: f32,
}

impl PdBalance {
    pub fn new(env: &LocomotionEnv) -> Self {
        let axes = env
            .robot()
            .joints
            .iter()
            .map(|j| {
                let name = j.name.to_lowercase();
                if name.contains("knee") || name.contains("ankle") || name.contains("yaw") {
                    [0.0, 0.0]
                } else {
                    [j.axis[0] as f32, j.axis[1] as f32]
                }
            })
            .collect();
        Self {
            k_tilt: 1.0,
            k_rate: 0.1,
            k_vel: 0.2,
            axes,
            scale: env.robot().action_scale as f32,
        }
    }
}

impl ReferencePolicy for PdBalance {
    fn describe(&self) -> String {
        "PD stand-and-balance controller".into()
    }

    fn act(
        &mut self,
        env: &LocomotionEnv,
        _obs: &[f32],
        out: &mut [f32],
    ) -> Result<(), TrainError> {
        let n = self.axes.len();
        for e in 0..env.num_envs() {
            let s = env.state(e);
            let [roll, pitch, _] = s.base_euler;
            let [wx, wy, _] = s.base_ang_vel;
            let [vx, vy, _] = s.base_lin_vel;
            for (j, a) in self.axes.iter().enumerate() {
                // Tilt about the joint axis and velocity across it (axis x z) move the foot under the fall.
                let tilt = a[0] * roll + a[1] * pitch;
                let rate = a[0] * wx + a[1] * wy;
                let across = a[1] * vx - a[0] * vy;
                let offset = -(self.k_tilt * tilt + self.k_rate * rate + self.k_vel * across);
                out[e * n + j] = offset / self.scale;
            }
        }
        Ok(())
    }
}
