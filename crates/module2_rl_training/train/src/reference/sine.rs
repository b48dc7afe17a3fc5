//! A sine-wave gait: joint targets oscillate around the default pose, per joint amplitude and phase.
use super::ReferencePolicy;
use crate::config::ReferenceConfig;
use crate::error::TrainError;
use anybipe_sim::LocomotionEnv;

/// Target q_j(t) = q0_j + amp_j * sin(2 pi (f t + phase_j)).
pub struct SineGait {
    frequency: f32,
    amplitudes: Vec<f32>,
    phases: Vec<f32>,
    scale: f32,
}

impl SineGait {
    /// From the `[train.reference]` settings; without amplitudes, a stepping pattern is derived
    /// from joint names: hips and knees of the left leg swing half a cycle apart from the right.
    pub fn new(env: &LocomotionEnv, cfg: &ReferenceConfig) -> Result<Self, String> {
        let joints = &env.robot().joints;
        let n = joints.len();
        let (amplitudes, phases) = if cfg.sine_amplitudes.is_empty() {
            let amp = joints
                .iter()
                .map(|j| {
                    let name = j.name.to_lowercase();
                    if name.contains("knee") {
                        0.3
                    } else if name.contains("hip")
                        && !name.contains("roll")
                        && !name.contains("yaw")
                    {
                        0.15
                    } else {
                        0.0
                    }
                })
                .collect();
            let phase = joints
                .iter()
                .map(|j| {
                    let name = j.name.to_lowercase();
                    if name.contains("right") || name.contains("_r_") || name.ends_with("_r") {
                        0.5
                    } else {
                        0.0
                    }
                })
                .collect();
            (amp, phase)
        } else {
            (
                cfg.sine_amplitudes.clone(),
                if cfg.sine_phases.is_empty() {
                    vec![0.0; n]
                } else {
                    cfg.sine_phases.clone()
                },
            )
        };
        if amplitudes.len() != n || phases.len() != n {
            return Err(format!(
                "sine_amplitudes and sine_phases need {n} values (one per joint), got {} and {}",
                amplitudes.len(),
                phases.len()
            ));
        }
        Ok(Self {
            frequency: cfg.sine_frequency,
            amplitudes,
            phases,
            scale: env.robot().action_scale as f32,
        })
    }
}

impl ReferencePolicy for SineGait {
    fn describe(&self) -> String {
        format!("sine gait at {} Hz", self.frequency)
    }

    fn act(
        &mut self,
        env: &LocomotionEnv,
        _obs: &[f32],
        out: &mut [f32],
    ) -> Result<(), TrainError> {
        let n = self.amplitudes.len();
        for e in 0..env.num_envs() {
            let t = env.state(e).episode_time;
            for j in 0..n {
                let offset = self.amplitudes[j]
                    * (std::f32::consts::TAU * (self.frequency * t + self.phases[j])).sin();
                out[e * n + j] = offset / self.scale;
            }
        }
        Ok(())
    }
}
