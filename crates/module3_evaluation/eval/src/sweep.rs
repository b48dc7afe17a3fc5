//! Which deployment difference breaks a policy: the twin once with every difference off (a world
//! matched to training), once per difference of the task's `[twin]` switched on alone, and once
//! with all of them. Each run goes through F and SA like any twin run.
use crate::config::{JointOrder, Solver, TwinConfig};
use crate::error::EvalError;
use crate::evaluation::Assessor;
use crate::homomorphic::TermReads;
use crate::twin::Twin;
use anybipe_policy::OnnxPolicy;
use anybipe_runfiles::evaluation::WorldResult;
use anybipe_sim::{RobotConfig, TaskConfig};
use anybipe_state::RewardFn;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The twin with every difference to training switched off (sensors stay noiseless sensors).
pub fn matched(task: &TaskConfig, twin: &TwinConfig) -> TwinConfig {
    TwinConfig {
        sim_dt: task.env.sim_dt,
        decimation: task.env.decimation,
        armature_scale: 1.0,
        damping_scale: 1.0,
        frictionloss_scale: 1.0,
        torque_speed_curve: false,
        latency_s: 0.0,
        imu_tilt_noise: 0.0,
        gyro_noise: 0.0,
        acc_noise: 0.0,
        encoder_noise: 0.0,
        encoder_vel_noise: 0.0,
        encoder_counts: 0,
        solver: Solver::Newton,
        contact_timeconst: 0.02,
        contact_dampratio: 1.0,
        friction: task.terrain.friction,
        joint_order: JointOrder::Named("policy".into()),
        ..twin.clone()
    }
}

type Apply = fn(&mut TwinConfig, &TwinConfig);

/// Each difference: its name and how it copies itself from the configured twin.
const DIFFERENCES: &[(&str, Apply)] = &[
    ("physics rate", |m, t| {
        m.sim_dt = t.sim_dt;
        m.decimation = t.decimation;
    }),
    ("joint armature", |m, t| m.armature_scale = t.armature_scale),
    ("joint damping", |m, t| m.damping_scale = t.damping_scale),
    ("joint friction loss", |m, t| {
        m.frictionloss_scale = t.frictionloss_scale
    }),
    ("torque-speed curve", |m, t| {
        m.torque_speed_curve = t.torque_speed_curve;
        m.torque_speed_knee = t.torque_speed_knee;
    }),
    ("latency", |m, t| m.latency_s = t.latency_s),
    ("IMU noise", |m, t| {
        m.imu_tilt_noise = t.imu_tilt_noise;
        m.gyro_noise = t.gyro_noise;
        m.acc_noise = t.acc_noise;
    }),
    ("encoder noise", |m, t| {
        m.encoder_noise = t.encoder_noise;
        m.encoder_vel_noise = t.encoder_vel_noise;
        m.encoder_counts = t.encoder_counts;
    }),
    ("solver", |m, t| m.solver = t.solver),
    ("contact softness", |m, t| {
        m.contact_timeconst = t.contact_timeconst;
        m.contact_dampratio = t.contact_dampratio;
    }),
    ("friction", |m, t| m.friction = t.friction),
    ("joint order", |m, t| m.joint_order = t.joint_order.clone()),
];

/// The worlds of a sweep: `none`, each difference the twin has, `all`.
pub fn worlds(task: &TaskConfig, twin: &TwinConfig) -> Vec<(String, TwinConfig)> {
    let base = matched(task, twin);
    let mut out = vec![("none".to_string(), base.clone())];
    for (name, apply) in DIFFERENCES {
        let mut c = base.clone();
        apply(&mut c, twin);
        if c != base {
            out.push((name.to_string(), c));
        }
    }
    out.push(("all".to_string(), twin.clone()));
    out
}

/// One world of the sweep and what F and SA found there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// `none`, a difference's name, or `all`.
    pub difference: String,
    pub result: WorldResult,
}

/// Runs the sweep on flat ground; logs go to `<out>/sweep/<difference>/`.
pub fn sweep(
    task: &TaskConfig,
    robot: &RobotConfig,
    policy: &OnnxPolicy,
    reward: &dyn RewardFn,
    reads: &TermReads,
    out: &Path,
) -> Result<Vec<SweepRow>, EvalError> {
    let assessor = Assessor::new(task, robot)?;
    let mut rows = Vec::new();
    for (name, cfg) in worlds(task, &assessor.twin) {
        let twin = Twin {
            task,
            robot,
            config: &cfg,
            policy,
        };
        let dir = out.join("sweep").join(name.replace(' ', "_"));
        let run = twin.run("flat", &dir)?;
        let mut result = assessor.world(&run.log, Some(run.planned_s), reward, reads)?;
        result.estimate.source = format!("twin:{name}");
        rows.push(SweepRow {
            difference: name,
            result,
        });
    }
    Ok(rows)
}

/// The sweep as a Markdown table: survival, tracking, E_train per second and the SA light.
pub fn table(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| difference (alone) | survival (s) | tracked forward velocity (m/s) | gt_success | SA |\n|---|---:|---:|---:|---|\n",
    );
    for r in rows {
        let e = &r.result.estimate;
        let fwd = e
            .figures
            .iter()
            .find(|f| f.name == anybipe_runfiles::evaluation::FORWARD_FIGURE)
            .map_or("n/m".into(), |f| {
                format!("{:.2} ({:.2})", f.value, f.target)
            });
        s.push_str(&format!(
            "| {} | {:.2} of {:.0} | {fwd} | {} | {} |\n",
            r.difference,
            e.survival_s,
            e.planned_s,
            e.value("gt_success")
                .map_or("n/m".into(), |v| format!("{v:.3}")),
            r.result.verdict.light.name()
        ));
    }
    s
}
