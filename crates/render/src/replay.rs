//! A log as a sequence of robot poses: the simulator's own base pose where the log has it (a twin
//! or `sim` deployment), otherwise the one a robot can compute from its sensors (the IMU's
//! orientation and the leg-odometry position of `anybipe_eval::estimator`, the same estimate F
//! uses), with the recorded joint angles.
use anybipe_eval::EvalError;
use anybipe_eval::foxglove::Measured;
use anybipe_eval::homomorphic::joint_map;
use anybipe_eval::tracker::Log;
use anybipe_sim::RobotModel;
use anybipe_sim::math::{quat_rotate_inverse, quat_to_euler, yaw_quat};
use std::path::Path;

/// The robot at one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Time since the start (s).
    pub t: f64,
    /// Base position (m, world) and orientation (w, x, y, z).
    pub base_pos: [f64; 3],
    pub base_quat: [f64; 4],
    /// Joint angles (rad) in the robot's (policy) order.
    pub joints: Vec<f64>,
    /// The command at this step.
    pub command: [f64; 3],
}

/// Where the base poses came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseSource {
    /// The simulator's truth (`/anybipe/sim`).
    Sim,
    /// IMU orientation and leg odometry.
    Estimate,
}

impl BaseSource {
    /// The word the video record uses.
    pub fn name(self) -> &'static str {
        match self {
            BaseSource::Sim => "sim",
            BaseSource::Estimate => "estimate",
        }
    }
}

/// The poses of every control step of `log`, joints remapped by name onto `robot`.
pub fn poses(
    log: &Log,
    path: &Path,
    robot: &RobotModel,
) -> Result<(Vec<Pose>, BaseSource), EvalError> {
    let map = joint_map(log, path, robot)?;
    let joints =
        |k: usize| -> Vec<f64> { map.iter().map(|&i| log.steps[k].joint_pos[i]).collect() };
    if !log.sim.is_empty() && log.sim.len() == log.steps.len() {
        let poses = log
            .steps
            .iter()
            .zip(&log.sim)
            .enumerate()
            .map(|(k, (s, truth))| Pose {
                t: s.t,
                base_pos: truth.base_pos,
                base_quat: truth.base_quat.unwrap_or(s.imu.quat),
                joints: joints(k),
                command: s.command,
            })
            .collect();
        return Ok((poses, BaseSource::Sim));
    }
    let mut measured = Measured::new(robot, log.meta.control_dt);
    let poses = log
        .steps
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let q = joints(k);
            Pose {
                t: s.t,
                base_pos: measured.base_pos(s.imu.quat, s.imu.acc, &q),
                base_quat: s.imu.quat,
                joints: q,
                command: s.command,
            }
        })
        .collect();
    Ok((poses, BaseSource::Estimate))
}

/// Mean forward velocity (m/s) of the base over `poses`, each step's displacement taken in the
/// heading frame of its start: what "tracked" means beside a commanded forward velocity.
pub fn mean_forward_velocity(poses: &[Pose]) -> f64 {
    if poses.len() < 2 {
        return 0.0;
    }
    let mut sum = 0.0;
    for w in poses.windows(2) {
        let dt = w[1].t - w[0].t;
        if dt <= 0.0 {
            continue;
        }
        let d = [0, 1, 2].map(|i| (w[1].base_pos[i] - w[0].base_pos[i]) / dt);
        let heading = yaw_quat(quat_to_euler(w[0].base_quat)[2]);
        sum += quat_rotate_inverse(heading, d)[0] * dt;
    }
    let span = poses[poses.len() - 1].t - poses[0].t;
    if span > 0.0 { sum / span } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t: f64, x: f64, y: f64, yaw: f64) -> Pose {
        Pose {
            t,
            base_pos: [x, y, 0.6],
            base_quat: yaw_quat(yaw),
            joints: vec![],
            command: [1.0, 0.0, 0.0],
        }
    }

    #[test]
    fn forward_velocity_is_measured_in_the_heading_frame() {
        // Walking 0.5 m/s along the world's y axis while facing +y is 0.5 m/s forward.
        let facing_y: Vec<Pose> = (0..11)
            .map(|k| {
                pose(
                    k as f64 * 0.1,
                    0.0,
                    0.05 * k as f64,
                    std::f64::consts::FRAC_PI_2,
                )
            })
            .collect();
        assert!((mean_forward_velocity(&facing_y) - 0.5).abs() < 1e-9);
        // The same motion while facing +x is sideways: no forward velocity.
        let facing_x: Vec<Pose> = (0..11)
            .map(|k| pose(k as f64 * 0.1, 0.0, 0.05 * k as f64, 0.0))
            .collect();
        assert!(mean_forward_velocity(&facing_x).abs() < 1e-9);
        assert_eq!(mean_forward_velocity(&facing_x[..1]), 0.0);
    }
}
