//! The homomorphic estimator F: rebuilds the state catalog from a state-tracker log the way the
//! mapping table says the deployment world can (sensors, estimator, kinematics, constants), runs
//! the candidate's own reward terms and the monitor terms on it, and maps the run to physical
//! figures. Fields the table marks unavailable are NaN in the rebuilt state, and a term that reads
//! one is reported as not measurable: never as zero.
use crate::error::EvalError;
use crate::estimator::{Kinematics, VelocityEstimator};
use crate::mapping::{Mapping, Source};
use crate::tracker::Log;
use anybipe_sim::math::quat_to_euler;
use anybipe_sim::{RobotModel, TaskConfig};
use anybipe_state::{RewardFn, State};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Fields read per term (from the reward's source, `anybipe_candidates::reads`).
pub type TermReads = BTreeMap<String, BTreeSet<String>>;

/// Fields the monitor terms read.
pub fn monitor_reads() -> TermReads {
    let f = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>();
    let names = anybipe_rewards::monitor::NAMES;
    BTreeMap::from([
        (names[0].to_string(), f(&[])),
        (names[1].to_string(), f(&["base_lin_vel", "commands"])),
        (names[2].to_string(), f(&["base_ang_vel", "commands"])),
        (
            names[3].to_string(),
            f(&["base_lin_vel", "base_ang_vel", "commands"]),
        ),
    ])
}

use anybipe_runfiles::evaluation::{Figure, Measured, WorldEstimate};

/// What F needs besides the log.
pub struct Context<'a> {
    pub task: &'a TaskConfig,
    pub robot: &'a RobotModel,
    pub mapping: &'a Mapping,
    /// The estimator's filter weight (the twin's `estimator_alpha`).
    pub estimator_alpha: f64,
    /// Lateral feet distance the robot should keep (m), the target of the feet-distance figure.
    pub feet_distance_target: f64,
}

/// Seconds after a command change that tracking figures skip (the robot's transient).
const SETTLE_S: f64 = 1.0;

/// Table 2's row of the share of tracking steps with no foot on the ground.
pub const FLIGHT_FIGURE: &str = "no foot on the ground";

fn mismatch(path: &Path, message: String) -> EvalError {
    EvalError::Mismatch {
        path: path.to_path_buf(),
        message,
    }
}

/// Index in the log's vectors of each robot joint (policy order), by name.
pub fn joint_map(log: &Log, path: &Path, robot: &RobotModel) -> Result<Vec<usize>, EvalError> {
    robot
        .joints
        .iter()
        .map(|j| {
            log.meta
                .joint_names
                .iter()
                .position(|n| *n == j.name)
                .ok_or_else(|| {
                    mismatch(
                        path,
                        format!(
                            "the log has no joint `{}` (meta.joint_names: {})",
                            j.name,
                            log.meta.joint_names.join(", ")
                        ),
                    )
                })
        })
        .collect()
}

/// Index in the log's foot vectors of each robot foot, by name.
fn foot_map(log: &Log, path: &Path, robot: &RobotModel) -> Result<Vec<usize>, EvalError> {
    robot
        .robot
        .feet
        .iter()
        .map(|f| {
            log.meta.feet.iter().position(|n| n == f).ok_or_else(|| {
                mismatch(
                    path,
                    format!(
                        "the log has no foot `{f}` (meta.feet: [{}])",
                        log.meta.feet.join(", ")
                    ),
                )
            })
        })
        .collect()
}

/// Runs F on a log: `reward` is the candidate's own compiled code, `reads` what its terms read.
pub fn estimate(
    log: &Log,
    path: &Path,
    ctx: &Context,
    reward: &dyn RewardFn,
    reads: &TermReads,
    planned_s: Option<f64>,
) -> Result<WorldEstimate, EvalError> {
    let map = ctx.mapping;
    let robot = ctx.robot;
    let joints = joint_map(log, path, robot)?;
    let sensed_contacts = map.source("feet_contact") == Source::Sensor;
    let sensed_forces = map.source("feet_contact_forces") == Source::Sensor;
    let feet = if sensed_contacts || sensed_forces {
        foot_map(log, path, robot)?
    } else {
        Vec::new()
    };
    for (i, s) in log.steps.iter().enumerate() {
        if sensed_contacts
            && s.foot_contacts
                .as_ref()
                .is_none_or(|c| c.len() != log.meta.feet.len())
        {
            return Err(mismatch(
                path,
                format!(
                    "the mapping reads feet_contact from a sensor, but state {i} has no foot_contacts for every foot"
                ),
            ));
        }
        if sensed_forces
            && s.foot_forces
                .as_ref()
                .is_none_or(|c| c.len() != log.meta.feet.len())
        {
            return Err(mismatch(
                path,
                format!(
                    "the mapping reads feet_contact_forces from a sensor, but state {i} has no foot_forces for every foot"
                ),
            ));
        }
        if s.action.len() != log.meta.joint_names.len() {
            return Err(mismatch(
                path,
                format!(
                    "state {i}: `action` has {} entries, meta.joint_names {}",
                    s.action.len(),
                    log.meta.joint_names.len()
                ),
            ));
        }
    }
    let dt = log.meta.control_dt;
    if !(dt > 0.0) {
        return Err(mismatch(path, "meta.control_dt must be positive".into()));
    }
    let last_t = log.steps.last().map_or(0.0, |s| s.t + dt);
    let end_t = log
        .events
        .iter()
        .filter(|e| e.kind == crate::tracker::EventKind::End)
        .map(|e| e.t)
        .next();
    let planned = planned_s.or(end_t).unwrap_or(last_t).max(dt);
    let stop_t = log
        .events
        .iter()
        .find(|e| e.kind == crate::tracker::EventKind::OperatorStop)
        .map(|e| e.t);
    let survival_s = log
        .fall_time()
        .into_iter()
        .chain(stop_t)
        .fold(last_t.min(planned), f64::min);

    let names = reward.term_names();
    let monitor = anybipe_rewards::monitor::terms();
    let monitor_names = monitor.term_names();
    let monitor_reads = monitor_reads();
    let missing_of = |name: &str, table: &TermReads| -> Option<Vec<String>> {
        table.get(name).map(|fields| {
            fields
                .iter()
                .filter(|f| !map.available(f))
                .cloned()
                .collect()
        })
    };
    // A term whose reads are unknown is measurable only while it stays finite on the poisoned state.
    let term_missing: Vec<Option<Vec<String>>> =
        names.iter().map(|n| missing_of(n, reads)).collect();
    let mon_missing: Vec<Option<Vec<String>>> = monitor_names
        .iter()
        .map(|n| missing_of(n, &monitor_reads))
        .collect();

    let n = robot.num_dof();
    let mut st = State::sized(n, robot.feet.len(), robot.penalize_bodies.len());
    fill_constants(&mut st, ctx, planned, dt);
    let nan = f32::NAN;
    if !map.available("body_contact_forces") {
        st.body_contact_forces.iter_mut().for_each(|x| *x = nan);
    }
    if !map.available("terrain_level") {
        st.terrain_level = nan;
    }
    let mut kin = Kinematics::new(robot);
    let mut est = VelocityEstimator::new(ctx.estimator_alpha, dt, kin.foot_stand_height);
    let mut term_vals = vec![0.0f32; names.len()];
    let mut mon_vals = vec![0.0f32; monitor_names.len()];
    let mut term_sums = vec![0.0f64; names.len()];
    let mut term_bad = vec![0usize; names.len()];
    let mut mon_sums = vec![0.0f64; monitor_names.len()];
    let mut mon_bad = vec![0usize; monitor_names.len()];
    let mut actions: Vec<Vec<f32>> = vec![vec![0.0; n]; 3];
    let mut last_contacts = vec![false; robot.feet.len()];
    let mut swing_peak = vec![0.0f32; robot.feet.len()];
    let mut figures = FigureAcc::default();
    let mut last_cmd = [f64::NAN; 3];
    let mut since_change = 0.0;
    let gait = ctx.task.observations.gait_clock;
    let mut est_err = (0.0f64, 0.0f64);
    for (k, rec) in log.steps.iter().enumerate() {
        let q: Vec<f64> = joints.iter().map(|&i| rec.joint_pos[i]).collect();
        let quat = rec.imu.quat;
        let offsets = kin.feet_offsets(quat, &q).to_vec();
        let sensed: Option<Vec<bool>> = sensed_contacts.then(|| {
            let c = rec.foot_contacts.as_ref().expect("checked above");
            feet.iter().map(|&i| c[i]).collect()
        });
        let e = est.update(quat, rec.imu.acc, &offsets, sensed.as_deref());
        // In a simulator's log, how far the estimate is from the truth (a sim-to-real figure).
        let sim = log.sim.get(k);
        if let Some(truth) = sim {
            let d = e.base_lin_vel[0] - truth.base_lin_vel[0];
            est_err.0 += d * d;
            est_err.1 += 1.0;
        }
        st.episode_step = k as u32 + 1;
        st.episode_time = rec.t as f32;
        st.base_quat = quat.map(|x| x as f32);
        st.base_euler = quat_to_euler(quat).map(|x| x as f32);
        st.projected_gravity = crate::estimator::projected_gravity(quat).map(|x| x as f32);
        st.base_ang_vel = rec.imu.gyro.map(|x| x as f32);
        st.last_base_lin_vel = st.base_lin_vel;
        let avail = |f: &str| map.available(f);
        st.base_lin_vel = if avail("base_lin_vel") {
            e.base_lin_vel.map(|x| x as f32)
        } else {
            [nan; 3]
        };
        if !avail("last_base_lin_vel") {
            st.last_base_lin_vel = [nan; 3];
        }
        st.base_pos = if avail("base_pos") {
            e.base_pos.map(|x| x as f32)
        } else {
            [nan; 3]
        };
        st.base_height = if avail("base_height") {
            e.base_height as f32
        } else {
            nan
        };
        for i in 0..n {
            let v = rec.joint_vel[joints[i]] as f32;
            st.last_dof_vel[i] = if k == 0 { v } else { st.dof_vel[i] };
            st.dof_pos[i] = q[i] as f32;
            st.dof_vel[i] = v;
            st.dof_acc[i] = if avail("dof_acc") {
                (st.dof_vel[i] - st.last_dof_vel[i]) / dt as f32
            } else {
                nan
            };
            st.torques[i] = if avail("torques") {
                rec.joint_torque[joints[i]] as f32
            } else {
                nan
            };
        }
        // The state after an action holds that action (training's convention): the action that
        // led here is the previous record's.
        st.last_last_actions.copy_from_slice(&actions[2]);
        st.last_actions.copy_from_slice(&actions[1]);
        st.actions.copy_from_slice(&actions[0]);
        actions.rotate_right(1);
        for (i, &j) in joints.iter().enumerate() {
            actions[0][i] = rec.action[j] as f32;
        }
        st.commands = [
            rec.command[0] as f32,
            rec.command[1] as f32,
            rec.command[2] as f32,
            0.0,
        ];
        let kin_ok = avail("feet_pos");
        for f in 0..robot.feet.len() {
            st.feet_pos[f] = if kin_ok {
                e.feet_pos[f].map(|x| x as f32)
            } else {
                [nan; 3]
            };
            st.feet_vel[f] = if avail("feet_vel") {
                e.feet_vel[f].map(|x| x as f32)
            } else {
                [nan; 3]
            };
            st.feet_height[f] = if avail("feet_height") {
                e.feet_height[f] as f32
            } else {
                nan
            };
            st.feet_contact_forces[f] = if sensed_forces {
                rec.foot_forces.as_ref().expect("checked above")[feet[f]].map(|x| x as f32)
            } else {
                [nan; 3]
            };
            // Contact timing exactly as the training env keeps it.
            let contact = avail("feet_contact") && e.contacts[f];
            anybipe_sim::contact::update_foot_timing(
                &mut st,
                f,
                contact,
                &mut last_contacts[f],
                &mut swing_peak[f],
                dt as f32,
            );
        }
        if gait {
            st.gait_phase = (st.episode_time / st.gait_period).fract();
        }
        reward.evaluate(&st, &mut term_vals);
        monitor.evaluate(&st, &mut mon_vals);
        accumulate(&term_vals, &term_missing, &mut term_sums, &mut term_bad, dt);
        accumulate(&mon_vals, &mon_missing, &mut mon_sums, &mut mon_bad, dt);
        // Physical figures, skipping the transient after each command change.
        if rec.command != last_cmd {
            last_cmd = rec.command;
            since_change = 0.0;
        }
        if since_change >= SETTLE_S {
            let truth = sim.map(StepTruth::of);
            figures.add(rec.command, &st, truth.as_ref(), &e.contacts, &offsets, dt);
        }
        since_change += dt;
    }
    let measured = |names: &[String],
                    missing: &[Option<Vec<String>>],
                    sums: &[f64],
                    bad: &[usize]|
     -> Vec<Measured> {
        names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let miss = missing[i].clone().unwrap_or_default();
                // Unknown reads: a NaN from a poisoned field means not measurable.
                let unknown_and_poisoned = missing[i].is_none() && bad[i] > 0;
                let value = (miss.is_empty() && !unknown_and_poisoned && bad[i] == 0)
                    .then(|| sums[i] / planned);
                Measured {
                    name: name.clone(),
                    value,
                    missing: if unknown_and_poisoned {
                        vec!["(a field marked unavailable)".into()]
                    } else {
                        miss
                    },
                    non_finite_steps: if missing[i].as_ref().is_some_and(|m| m.is_empty()) {
                        bad[i]
                    } else {
                        0
                    },
                }
            })
            .collect()
    };
    let mut out_figures = figures.finish(map, ctx.feet_distance_target);
    out_figures.insert(
        out_figures.len().min(1),
        Figure {
            name: "survival".into(),
            value: survival_s,
            target: planned,
            unit: "s".into(),
        },
    );
    if est_err.1 > 0.0 && map.source("base_lin_vel") == Source::Estimator {
        out_figures.push(Figure {
            name: "velocity estimate error (RMS, forward)".into(),
            value: (est_err.0 / est_err.1).sqrt(),
            target: 0.0,
            unit: "m/s".into(),
        });
    }
    Ok(WorldEstimate {
        source: log.meta.source.clone(),
        planned_s: planned,
        survival_s,
        fell: log.fall_time().is_some(),
        operator_stop: log.operator_stopped(),
        terms: measured(&names, &term_missing, &term_sums, &term_bad),
        monitor: measured(&monitor_names, &mon_missing, &mon_sums, &mon_bad),
        figures: out_figures,
        steps: log.steps.len(),
    })
}

fn accumulate(
    vals: &[f32],
    missing: &[Option<Vec<String>>],
    sums: &mut [f64],
    bad: &mut [usize],
    dt: f64,
) {
    for i in 0..vals.len() {
        if missing[i].as_ref().is_some_and(|m| !m.is_empty()) {
            continue;
        }
        if vals[i].is_finite() {
            sums[i] += vals[i] as f64 * dt;
        } else {
            bad[i] += 1;
        }
    }
}

/// Constants from the robot and task files.
fn fill_constants(st: &mut State, ctx: &Context, planned: f64, dt: f64) {
    st.dt = dt as f32;
    st.max_episode_time = planned as f32;
    st.base_height_target = ctx.robot.robot.nominal_base_height as f32;
    st.gait_period = ctx.task.observations.gait_period as f32;
    st.total_mass = ctx.robot.total_mass as f32;
    st.terrain_level = 0.0;
    for (i, j) in ctx.robot.joints.iter().enumerate() {
        st.default_dof_pos[i] = j.default as f32;
        st.dof_pos_limits_lower[i] = j.range[0] as f32;
        st.dof_pos_limits_upper[i] = j.range[1] as f32;
        st.dof_vel_limits[i] = j.velocity_limit as f32;
        st.torque_limits[i] = j.torque_limit as f32;
    }
}

/// Running sums of the physical figures.
#[derive(Default)]
struct FigureAcc {
    track_n: f64,
    vx: f64,
    vx_cmd: f64,
    wz: f64,
    wz_cmd: f64,
    still_s: f64,
    zero_s: f64,
    feet_n: f64,
    feet_sum: f64,
    feet_min: Option<f64>,
    /// Whether the velocity figures come from a simulator's truth.
    truth: bool,
    /// Moving steps with no foot on the ground, of `track_n`.
    flight_n: f64,
}

/// A foot carrying less than this vertical force (N) counts as off the ground in a simulator's
/// truth.
const FLIGHT_FORCE_N: f64 = 5.0;

/// What a simulator knows at one step that the figures prefer over the estimate: the base's true
/// velocity (base frame) and which feet carry load.
struct StepTruth {
    base_lin_vel: [f64; 3],
    loaded: usize,
}

impl StepTruth {
    fn of(t: &crate::tracker::SimTruth) -> Self {
        Self {
            base_lin_vel: t.base_lin_vel,
            loaded: t
                .foot_forces
                .iter()
                .filter(|f| f[2] > FLIGHT_FORCE_N)
                .count(),
        }
    }
}

impl FigureAcc {
    /// One step's figures. The velocity figures read the truth where the log has it (a twin
    /// run): whether a policy walks is a fact of the motion, not of how well leg odometry sees it
    /// (a hopping or shuffling gait leaves no foot still, and odometry reads it as standing).
    /// Real logs have only the estimate.
    fn add(
        &mut self,
        cmd: [f64; 3],
        st: &State,
        truth: Option<&StepTruth>,
        contacts: &[bool],
        offsets: &[[f64; 3]],
        dt: f64,
    ) {
        let moving = cmd.iter().any(|c| *c != 0.0);
        let v = match truth {
            Some(t) => {
                self.truth = true;
                t.base_lin_vel
            }
            None => st.base_lin_vel.map(f64::from),
        };
        if moving {
            self.track_n += 1.0;
            let on_ground = truth.map_or(contacts.iter().filter(|c| **c).count(), |t| t.loaded);
            if on_ground == 0 {
                self.flight_n += 1.0;
            }
            self.vx += v[0];
            self.vx_cmd += cmd[0];
            self.wz += st.base_ang_vel[2] as f64;
            self.wz_cmd += cmd[2];
        } else {
            self.zero_s += dt;
            let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
            if speed < 0.1 && (st.base_ang_vel[2] as f64).abs() < 0.2 {
                self.still_s += dt;
            }
        }
        if offsets.len() >= 2 {
            // Lateral distance between the first two feet in the base's heading frame.
            let yaw = st.base_euler[2] as f64;
            let d = [offsets[0][0] - offsets[1][0], offsets[0][1] - offsets[1][1]];
            let lateral = (-yaw.sin() * d[0] + yaw.cos() * d[1]).abs();
            self.feet_n += 1.0;
            self.feet_sum += lateral;
            self.feet_min = Some(self.feet_min.map_or(lateral, |m: f64| m.min(lateral)));
        }
    }

    fn finish(&self, map: &Mapping, feet_target: f64) -> Vec<Figure> {
        let fig = |name: &str, value: f64, target: f64, unit: &str| Figure {
            name: name.into(),
            value,
            target,
            unit: unit.into(),
        };
        let mut out = Vec::new();
        let velocity = self.truth || map.available("base_lin_vel");
        if self.track_n > 0.0 && velocity {
            out.push(fig(
                anybipe_runfiles::evaluation::FORWARD_FIGURE,
                self.vx / self.track_n,
                self.vx_cmd / self.track_n,
                "m/s",
            ));
        }
        if self.track_n > 0.0 {
            out.push(fig(
                "tracked yaw rate",
                self.wz / self.track_n,
                self.wz_cmd / self.track_n,
                "rad/s",
            ));
        }
        if self.zero_s > 0.0 && velocity {
            out.push(fig("standing still", self.still_s, self.zero_s, "s"));
        }
        if self.track_n > 0.0 && (self.truth || map.available("feet_contact")) {
            // A walking gait always has a foot down; hopping and running have flight phases.
            out.push(fig(
                FLIGHT_FIGURE,
                self.flight_n / self.track_n,
                0.0,
                "share of tracking",
            ));
        }
        if self.feet_n > 0.0 && map.available("feet_pos") {
            out.push(fig(
                "feet distance (mean)",
                self.feet_sum / self.feet_n,
                feet_target,
                "m",
            ));
            out.push(fig(
                "feet distance (min)",
                self.feet_min.unwrap_or(0.0),
                feet_target,
                "m",
            ));
        }
        out
    }
}
