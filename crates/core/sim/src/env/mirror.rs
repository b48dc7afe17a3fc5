//! Left-right mirror symmetry of a biped: how an observation and an action change when the world is
//! reflected in the base's x-z plane. PPO's symmetry augmentation (rsl_rl's `symmetry_cfg`) trains
//! on every sample and its mirror image, so a gait learnt on one side holds on the other.
//!
//! The joint pairs and signs come from the model, not from names: at the default pose each joint's
//! partner is the joint whose anchor is the mirror image of its own, and whose axis is parallel to
//! the mirrored axis. Reflecting a rotation of angle q about axis a gives a rotation of -q about
//! M a (M = diag(1, -1, 1), a reflection), so the partner's angle is -q when its axis is M a (a
//! roll or yaw joint) and +q when it is -M a (a pitch joint).
use super::obs::ObsLayout;
use crate::config::TaskConfig;
use crate::error::{Result, SimError};
use crate::model::RobotModel;
use mujoco_rs::prelude::*;

/// `out[i] = sign[i] * x[src[i]]`: a permutation with sign flips, its own inverse for a mirror.
#[derive(Debug, Clone, PartialEq)]
pub struct SignedPerm {
    pub src: Vec<usize>,
    pub sign: Vec<f32>,
}

impl SignedPerm {
    /// Length of the vectors it maps.
    pub fn len(&self) -> usize {
        self.src.len()
    }

    /// True when it maps empty vectors.
    pub fn is_empty(&self) -> bool {
        self.src.is_empty()
    }

    /// Appends the images of the `rows` rows of `x` (row-major, `len()` wide) to `out`.
    pub fn extend_rows(&self, x: &[f32], out: &mut Vec<f32>) {
        let n = self.len();
        if n == 0 {
            return;
        }
        for row in x.chunks_exact(n) {
            out.extend(self.src.iter().zip(&self.sign).map(|(&s, &g)| g * row[s]));
        }
    }

    /// Applying it twice gives the identity (what a reflection must satisfy).
    pub fn is_involution(&self) -> bool {
        self.src
            .iter()
            .enumerate()
            .all(|(i, &s)| self.src[s] == i && self.sign[s] == self.sign[i])
    }
}

/// The mirror maps of one task's observations and actions.
#[derive(Debug, Clone, PartialEq)]
pub struct Mirror {
    /// Policy observation.
    pub policy: SignedPerm,
    /// Privileged (critic) observation.
    pub privileged: SignedPerm,
    /// Actions (and joints, in the robot file's order).
    pub actions: SignedPerm,
    /// Joint names as `left <-> right (sign)`, for the log.
    pub pairs: Vec<String>,
}

/// Positions closer than this (m) are the same point.
const POS_TOL: f64 = 2e-3;
/// Unit axes whose dot product is above this are parallel.
const AXIS_TOL: f64 = 0.999;

impl Mirror {
    /// The maps of `layout` (built from `task` and `robot`); an error names the joint, foot or
    /// observation entry that has no mirror image.
    pub fn new(task: &TaskConfig, robot: &RobotModel, layout: &ObsLayout) -> Result<Self> {
        let path = &robot.robot.path;
        let bad = |key: &str, msg: String| SimError::invalid(path, key, msg);
        let model = &robot.model;
        let mut data = MjData::new(model.clone());
        // Every actuated joint at its default pose (locked joints sit there already).
        for j in &robot.joints {
            data.qpos_mut()[j.qpos_adr] = j.default;
        }
        data.kinematics();
        let base = robot.base_body;
        let (bp, bm) = (data.xpos()[base], data.xmat()[base]);
        // World to base frame.
        let local = |v: [f64; 3], point: bool| -> [f64; 3] {
            let d = if point {
                [v[0] - bp[0], v[1] - bp[1], v[2] - bp[2]]
            } else {
                v
            };
            [0, 1, 2].map(|c| (0..3).map(|r| bm[r * 3 + c] * d[r]).sum())
        };
        let mirror = |v: [f64; 3]| [v[0], -v[1], v[2]];
        let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < POS_TOL);
        let dot = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| a[k] * b[k]).sum::<f64>();

        let n = robot.joints.len();
        let mut anchors = Vec::with_capacity(n);
        let mut axes = Vec::with_capacity(n);
        for j in &robot.joints {
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &j.name)
                .expect("resolved when the model was built");
            anchors.push(local(data.xanchor()[id], true));
            axes.push(local(data.xaxis()[id], false));
        }
        let mut actions = SignedPerm {
            src: vec![0; n],
            sign: vec![0.0; n],
        };
        let mut pairs = Vec::new();
        for i in 0..n {
            let (mp, ma) = (mirror(anchors[i]), mirror(axes[i]));
            let found = (0..n).find_map(|k| {
                let d = dot(axes[k], ma);
                (close(anchors[k], mp) && d.abs() > AXIS_TOL).then_some((k, -d.signum() as f32))
            });
            let Some((k, sign)) = found else {
                return Err(bad(
                    "joints",
                    format!(
                        "joint `{}` has no mirror image: no actuated joint sits at its anchor reflected in the base's x-z plane with a parallel axis (the robot is not left-right symmetric; switch off `train.algorithm.symmetry_cfg`)",
                        robot.joints[i].name
                    ),
                ));
            };
            let (q, qk) = (robot.joints[i].default, robot.joints[k].default);
            if (qk - sign as f64 * q).abs() > 1e-6 {
                return Err(bad(
                    "default_pose",
                    format!(
                        "is not mirror-symmetric: `{}` is {q} and its mirror `{}` is {qk}, expected {}",
                        robot.joints[i].name,
                        robot.joints[k].name,
                        sign as f64 * q
                    ),
                ));
            }
            actions.src[i] = k;
            actions.sign[i] = sign;
            if i <= k {
                pairs.push(format!(
                    "{} <-> {} ({})",
                    robot.joints[i].name,
                    robot.joints[k].name,
                    if sign > 0.0 { "+" } else { "-" }
                ));
            }
        }
        debug_assert!(actions.is_involution());

        // Feet pair by position, with the joints' tolerance (the legs above them mirror already).
        let feet: Vec<[f64; 3]> = robot
            .feet
            .iter()
            .map(|&b| local(data.xpos()[b], true))
            .collect();
        let foot_of = feet
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let m = mirror(*f);
                (0..feet.len()).find(|&k| close(feet[k], m)).ok_or_else(|| {
                    bad(
                        "feet",
                        format!(
                            "foot `{}` has no mirror image among the feet",
                            robot.robot.feet[i]
                        ),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;

        let joint_index = |name: &str| robot.joints.iter().position(|j| j.name == name);
        let foot_index = |name: &str| robot.robot.feet.iter().position(|f| f == name);
        let ys = &task.observations.measured_points_y;
        let rule = |name: &str| -> Option<(String, f32)> {
            let axis_sign = |a: &str, flip: [f32; 3]| match a {
                "x" => Some(flip[0]),
                "y" => Some(flip[1]),
                "z" => Some(flip[2]),
                _ => None,
            };
            let same = |s: f32| Some((name.to_string(), s));
            if let Some(a) = name.strip_prefix("base_lin_vel_") {
                return same(axis_sign(a, [1.0, -1.0, 1.0])?);
            }
            if let Some(a) = name.strip_prefix("projected_gravity_") {
                return same(axis_sign(a, [1.0, -1.0, 1.0])?);
            }
            if let Some(a) = name.strip_prefix("base_ang_vel_") {
                // An angular velocity is a pseudovector: it mirrors as -M w.
                return same(axis_sign(a, [-1.0, 1.0, -1.0])?);
            }
            match name {
                "command_lin_vel_x" | "friction" | "added_mass" | "motor_strength" => {
                    return same(1.0);
                }
                "command_lin_vel_y" | "command_ang_vel_yaw" => return same(-1.0),
                // The other foot's phase: half a period on.
                "gait_sin" | "gait_cos" => return same(-1.0),
                _ => {}
            }
            for prefix in ["dof_pos_", "dof_vel_", "action_"] {
                if let Some(j) = name.strip_prefix(prefix) {
                    let i = joint_index(j)?;
                    let k = actions.src[i];
                    return Some((format!("{prefix}{}", robot.joints[k].name), actions.sign[i]));
                }
            }
            if let Some(rest) = name.strip_prefix("contact_force_") {
                let (foot, a) = rest.rsplit_once('_')?;
                let k = foot_of[foot_index(foot)?];
                let s = axis_sign(a, [1.0, -1.0, 1.0])?;
                return Some((format!("contact_force_{}_{a}", robot.robot.feet[k]), s));
            }
            if let Some(rest) = name.strip_prefix("height_") {
                let (i, j) = rest.split_once('_')?;
                let j: usize = j.parse().ok()?;
                let y = *ys.get(j)?;
                let k = ys.iter().position(|v| (v + y).abs() < 1e-9)?;
                return Some((format!("height_{i}_{k}"), 1.0));
            }
            None
        };
        let map = |names: &[String], which: &str| -> Result<SignedPerm> {
            let mut p = SignedPerm {
                src: Vec::with_capacity(names.len()),
                sign: Vec::with_capacity(names.len()),
            };
            for name in names {
                let (image, sign) = rule(name).ok_or_else(|| {
                    bad(
                        "observations",
                        format!("the {which} observation `{name}` has no mirror image"),
                    )
                })?;
                let k = names.iter().position(|n| *n == image).ok_or_else(|| {
                    bad(
                        "observations",
                        format!(
                            "the {which} observation `{name}` mirrors to `{image}`, which it does not have"
                        ),
                    )
                })?;
                p.src.push(k);
                p.sign.push(sign);
            }
            Ok(p)
        };
        Ok(Self {
            policy: map(&layout.policy, "policy")?,
            privileged: map(&layout.privileged, "privileged")?,
            actions,
            pairs,
        })
    }
}
