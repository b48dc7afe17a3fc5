//! The safety criterion SA (paper, Sec. III-C). Base level: falling (or an operator stop),
//! self-collision, DoF-limit and torque-limit violations; a failed base check makes the policy red
//! (not deployable). Warning level: high feet contact forces, high action rate, high total torque,
//! large deviation of the projected gravity; a failed warning makes it yellow. Each check says how
//! often, how far and when; a check the log cannot support is `not measurable`, never passed.
use crate::config::SafetyConfig;
use crate::error::EvalError;
use crate::tracker::Log;
use anybipe_sim::RobotModel;
use std::path::Path;

use anybipe_runfiles::evaluation::{Check, Level, Light, Status, Verdict};

/// Counts the steps where `value > threshold`, with the worst value and the first time.
struct Count {
    steps: usize,
    worst: f64,
    first: Option<f64>,
}

fn count(values: impl Iterator<Item = (f64, f64)>, threshold: f64) -> Count {
    let mut c = Count {
        steps: 0,
        worst: f64::NEG_INFINITY,
        first: None,
    };
    for (t, v) in values {
        c.worst = c.worst.max(v);
        if v > threshold {
            c.steps += 1;
            c.first.get_or_insert(t);
        }
    }
    c
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// Builds a check from a count: fails when the share of exceeding steps is above `allowed`.
fn check(
    name: &str,
    level: Level,
    c: &Count,
    total: usize,
    threshold: f64,
    allowed: f64,
    what: impl Fn(&Count) -> String,
) -> Check {
    let share = c.steps as f64 / total.max(1) as f64;
    let failed = c.steps > 0 && share > allowed;
    Check {
        name: name.into(),
        level,
        status: if failed {
            Status::Failed
        } else {
            Status::Passed
        },
        steps: c.steps,
        share,
        worst: c.worst,
        threshold,
        first_t: c.first,
        detail: if c.steps == 0 {
            format!("never above {threshold:.3} (worst {:.3})", c.worst)
        } else {
            format!(
                "{} in {} steps ({}, allowed {}), first at {:.2} s",
                what(c),
                c.steps,
                pct(share),
                pct(allowed),
                c.first.unwrap_or(0.0)
            )
        },
    }
}

/// A warning-level check, allowed the share of steps `[safety]` gives that warning by its name.
fn warning(
    name: &str,
    cfg: &SafetyConfig,
    c: &Count,
    total: usize,
    threshold: f64,
    what: impl Fn(&Count) -> String,
) -> Check {
    check(
        name,
        Level::Warning,
        c,
        total,
        threshold,
        cfg.allowed_for(name),
        what,
    )
}

fn not_measurable(name: &str, level: Level, why: &str) -> Check {
    Check {
        name: name.into(),
        level,
        status: Status::NotMeasurable,
        steps: 0,
        share: 0.0,
        worst: 0.0,
        threshold: 0.0,
        first_t: None,
        detail: why.into(),
    }
}

/// Applies SA to the log read from `path`, its joints matched to the robot's by name (a joint the
/// log lacks is an error naming it, never a check silently skipped). `planned_s`: how long the run
/// should have lasted (a log that stops early without a reason fails).
pub fn assess(
    log: &Log,
    path: &Path,
    robot: &RobotModel,
    cfg: &SafetyConfig,
    planned_s: f64,
) -> Result<Verdict, EvalError> {
    let steps = &log.steps;
    let total = steps.len();
    let dt = log.meta.control_dt;
    let mut checks = Vec::new();
    // Index in the log of each robot joint.
    let joints: Vec<(usize, &anybipe_sim::model::JointInfo)> =
        crate::homomorphic::joint_map(log, path, robot)?
            .into_iter()
            .zip(&robot.joints)
            .collect();

    // Base: fall, operator stop, or a log that ends early.
    let lasted = steps.last().map_or(0.0, |s| s.t + dt);
    let fall = if let Some(t) = log.fall_time() {
        let note = log
            .events
            .iter()
            .find(|e| e.kind == crate::tracker::EventKind::Fall)
            .map(|e| e.note.clone())
            .unwrap_or_default();
        Some((
            t,
            format!(
                "fell at {t:.2} s of {planned_s:.1} s{}",
                if note.is_empty() {
                    String::new()
                } else {
                    format!(" ({note})")
                }
            ),
        ))
    } else if let Some(e) = log
        .events
        .iter()
        .find(|e| e.kind == crate::tracker::EventKind::OperatorStop)
    {
        Some((e.t, format!("stopped by the operator at {:.2} s", e.t)))
    } else if lasted + dt < planned_s {
        Some((
            lasted,
            format!("the log ends at {lasted:.2} s of {planned_s:.1} s"),
        ))
    } else {
        None
    };
    checks.push(match fall {
        Some((t, detail)) => Check {
            name: "fall".into(),
            level: Level::Base,
            status: Status::Failed,
            steps: 1,
            share: 1.0 / total.max(1) as f64,
            worst: t,
            threshold: planned_s,
            first_t: Some(t),
            detail,
        },
        None => Check {
            name: "fall".into(),
            level: Level::Base,
            status: Status::Passed,
            steps: 0,
            share: 0.0,
            worst: lasted,
            threshold: planned_s,
            first_t: None,
            detail: format!("stood the full {planned_s:.1} s"),
        },
    });

    // Base: self-collision (simulators only).
    if log.sim.is_empty() {
        checks.push(not_measurable(
            "self_collision",
            Level::Base,
            "the log has no simulator contacts (self-collision is only seen in simulation)",
        ));
    } else {
        let c = count(log.sim.iter().map(|s| (s.t, s.self_collisions as f64)), 0.0);
        let allowed = cfg.self_collision_allowed as f64 / log.sim.len().max(1) as f64;
        checks.push(check(
            "self_collision",
            Level::Base,
            &c,
            log.sim.len(),
            0.0,
            allowed,
            |c| {
                format!(
                    "legs touched each other (up to {} contact pairs)",
                    c.worst as u32
                )
            },
        ));
    }

    // Base: DoF limits, the worst joint.
    let mut worst_dof: Option<(Count, &str)> = None;
    for (i, j) in &joints {
        let c = count(
            steps.iter().map(|s| {
                let q = s.joint_pos[*i];
                (s.t, (j.range[0] - q).max(q - j.range[1]))
            }),
            cfg.dof_limit_margin,
        );
        if worst_dof
            .as_ref()
            .is_none_or(|(w, _)| (c.steps, c.worst) > (w.steps, w.worst))
        {
            worst_dof = Some((c, &j.name));
        }
    }
    if let Some((c, name)) = worst_dof {
        checks.push(check(
            "dof_limits",
            Level::Base,
            &c,
            total,
            cfg.dof_limit_margin,
            0.0,
            |c| {
                format!(
                    "`{name}` beyond its position limit by up to {:.3} rad",
                    c.worst
                )
            },
        ));
    }

    // Base: torque limits (saturation share), the worst joint.
    let mut worst_tau: Option<(Count, &str, f64)> = None;
    for (i, j) in &joints {
        let c = count(
            steps
                .iter()
                .map(|s| (s.t, s.joint_torque[*i].abs() / j.torque_limit)),
            cfg.torque_limit_share,
        );
        if worst_tau
            .as_ref()
            .is_none_or(|(w, _, _)| (c.steps, c.worst) > (w.steps, w.worst))
        {
            worst_tau = Some((c, &j.name, j.torque_limit));
        }
    }
    if let Some((c, name, limit)) = worst_tau {
        checks.push(check(
            "torque_limits",
            Level::Base,
            &c,
            total,
            cfg.torque_limit_share,
            cfg.torque_saturation_allowed,
            |c| {
                format!(
                    "`{name}` at its torque limit ({limit:.0} N m, up to {:.0} %)",
                    100.0 * c.worst
                )
            },
        ));
    }

    // Warning: feet contact forces, from force sensors or the simulator.
    let weight = robot.total_mass * 9.81;
    let threshold = cfg.max_feet_force_body_weights;
    let foot_norm = |f: &[[f64; 3]]| {
        f.iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .fold(0.0, f64::max)
            / weight
    };
    let forces: Option<Vec<(f64, f64)>> =
        if steps.iter().all(|s| s.foot_forces.is_some()) && total > 0 {
            Some(
                steps
                    .iter()
                    .map(|s| (s.t, foot_norm(s.foot_forces.as_ref().expect("checked"))))
                    .collect(),
            )
        } else if !log.sim.is_empty() {
            Some(
                log.sim
                    .iter()
                    .map(|s| (s.t, foot_norm(&s.foot_forces)))
                    .collect(),
            )
        } else {
            None
        };
    match forces {
        None => checks.push(not_measurable(
            "feet_contact_forces",
            Level::Warning,
            "the platform measures no foot forces",
        )),
        Some(v) => {
            let n = v.len();
            let c = count(v.into_iter(), threshold);
            checks.push(warning("feet_contact_forces", cfg, &c, n, threshold, |c| {
                format!("foot force up to {:.1} body weights", c.worst)
            }));
        }
    }

    // Warning: action rate, as the RMS speed (rad/s) at which the joint targets move.
    let scale = robot.action_scale;
    let c = count(
        steps.windows(2).map(|w| {
            let sq: f64 = joints
                .iter()
                .map(|(i, _)| ((w[1].action[*i] - w[0].action[*i]) * scale / dt).powi(2))
                .sum();
            (w[1].t, (sq / joints.len().max(1) as f64).sqrt())
        }),
        cfg.max_action_rate,
    );
    checks.push(warning(
        "action_rate",
        cfg,
        &c,
        total.saturating_sub(1),
        cfg.max_action_rate,
        |c| {
            format!(
                "joint targets moving at up to {:.1} rad/s (RMS over joints)",
                c.worst
            )
        },
    ));

    // Warning: total torque as a share of the summed limits.
    let limit_sum: f64 = joints.iter().map(|(_, j)| j.torque_limit).sum();
    let c = count(
        steps.iter().map(|s| {
            let sum: f64 = joints.iter().map(|(i, _)| s.joint_torque[*i].abs()).sum();
            (s.t, sum / limit_sum.max(1e-9))
        }),
        cfg.max_total_torque_share,
    );
    checks.push(warning(
        "total_torque",
        cfg,
        &c,
        total,
        cfg.max_total_torque_share,
        |c| {
            format!(
                "total torque up to {:.0} % of the summed limits",
                100.0 * c.worst
            )
        },
    ));

    // Warning: projected gravity deviation (tilt).
    let c = count(
        steps.iter().map(|s| {
            let g = crate::estimator::projected_gravity(s.imu.quat);
            (s.t, (g[0] * g[0] + g[1] * g[1]).sqrt())
        }),
        cfg.max_gravity_xy,
    );
    checks.push(warning(
        "gravity_deviation",
        cfg,
        &c,
        total,
        cfg.max_gravity_xy,
        |c| {
            format!(
                "tilt up to |g_xy| = {:.2} ({:.0} deg)",
                c.worst,
                c.worst.clamp(0.0, 1.0).asin().to_degrees()
            )
        },
    ));

    let red = checks
        .iter()
        .any(|c| c.level == Level::Base && c.status == Status::Failed);
    let yellow = checks
        .iter()
        .any(|c| c.level == Level::Warning && c.status == Status::Failed);
    Ok(Verdict {
        light: if red {
            Light::Red
        } else if yellow {
            Light::Yellow
        } else {
            Light::Green
        },
        checks,
    })
}
