//! Observation layout (legged_gym order and scales) and its names, so that a reference policy or an
//! exported network can declare which entries it reads.
use crate::config::TaskConfig;
use crate::model::RobotModel;

/// Sizes and names of the policy and critic observations.
#[derive(Debug, Clone)]
pub struct ObsLayout {
    /// Names of the policy observation entries.
    pub policy: Vec<String>,
    /// Names of the privileged (critic) observation entries.
    pub privileged: Vec<String>,
    /// Uniform noise amplitude per policy entry (already scaled).
    pub noise: Vec<f32>,
}

impl ObsLayout {
    /// The layout for a task and robot.
    pub fn new(task: &TaskConfig, robot: &RobotModel) -> Self {
        let o = &task.observations;
        let s = &o.scales;
        let nz = &o.noise;
        let level = if nz.enabled { nz.level } else { 0.0 };
        let mut policy = Vec::new();
        let mut noise = Vec::new();
        let push = |names: &mut Vec<String>, noise: &mut Vec<f32>, name: String, amp: f64| {
            names.push(name);
            noise.push((amp * level) as f32);
        };
        let xyz = ["x", "y", "z"];
        if o.base_lin_vel {
            for a in xyz {
                push(
                    &mut policy,
                    &mut noise,
                    format!("base_lin_vel_{a}"),
                    nz.lin_vel * s.lin_vel,
                );
            }
        }
        for a in xyz {
            push(
                &mut policy,
                &mut noise,
                format!("base_ang_vel_{a}"),
                nz.ang_vel * s.ang_vel,
            );
        }
        for a in xyz {
            push(
                &mut policy,
                &mut noise,
                format!("projected_gravity_{a}"),
                nz.gravity,
            );
        }
        for c in [
            "command_lin_vel_x",
            "command_lin_vel_y",
            "command_ang_vel_yaw",
        ] {
            push(&mut policy, &mut noise, c.to_string(), 0.0);
        }
        for j in &robot.joints {
            push(
                &mut policy,
                &mut noise,
                format!("dof_pos_{}", j.name),
                nz.dof_pos * s.dof_pos,
            );
        }
        for j in &robot.joints {
            push(
                &mut policy,
                &mut noise,
                format!("dof_vel_{}", j.name),
                nz.dof_vel * s.dof_vel,
            );
        }
        for j in &robot.joints {
            push(&mut policy, &mut noise, format!("action_{}", j.name), 0.0);
        }
        if o.gait_clock {
            push(&mut policy, &mut noise, "gait_sin".into(), 0.0);
            push(&mut policy, &mut noise, "gait_cos".into(), 0.0);
        }
        let mut privileged: Vec<String> = Vec::new();
        if !o.base_lin_vel {
            privileged.extend(xyz.iter().map(|a| format!("base_lin_vel_{a}")));
        }
        privileged.extend(policy.iter().cloned());
        if o.height_samples && robot_has_heights(task) {
            for (i, _) in o.measured_points_x.iter().enumerate() {
                for (j, _) in o.measured_points_y.iter().enumerate() {
                    privileged.push(format!("height_{i}_{j}"));
                }
            }
        }
        for f in &robot.robot.feet {
            for a in xyz {
                privileged.push(format!("contact_force_{f}_{a}"));
            }
        }
        privileged.extend(["friction", "added_mass", "motor_strength"].map(String::from));
        Self {
            policy,
            privileged,
            noise,
        }
    }

    /// Length of the policy observation.
    pub fn num_obs(&self) -> usize {
        self.policy.len()
    }

    /// Length of the privileged observation.
    pub fn num_privileged(&self) -> usize {
        self.privileged.len()
    }
}

/// Height samples go to the critic only on a height field (on a plane they are constant).
pub(crate) fn robot_has_heights(task: &TaskConfig) -> bool {
    task.terrain.kind == crate::config::TerrainKind::Grid
}
