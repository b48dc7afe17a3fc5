//! The control loop: a fixed period (the task's policy rate) that accounts for every deadline;
//! each step reads the robot's newest state, lets the supervisor decide, runs the policy when it
//! drives (the twin's observation code), sends the command, and logs the step. The log is the
//! state tracker's MCAP, flushed every second.
use crate::commands::Commands;
use crate::config::DeployConfig;
use crate::error::DeployError;
use crate::robot::{Robot, RobotState};
use crate::supervisor::{Fault, Joints, Mode, Supervisor, Transition};
use anybipe_eval::observe::{Measurement, ObservationBuilder};
use anybipe_eval::tracker::{Event, EventKind, Imu, Meta, StepRecord, TrackerWriter};
use anybipe_policy::OnnxPolicy;
use anybipe_sim::{RobotModel, TaskConfig};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What a deployment is asked.
#[derive(Debug, Clone)]
pub struct DeployOptions {
    /// Seconds to run in all (waiting, damping and the ramp included).
    pub duration_s: f64,
    /// The velocity commands: a schedule over the policy's time (from when it takes over), or a
    /// live source (keyboard, gamepad) polled every step.
    pub commands: Commands,
    /// The state-tracker log to write.
    pub log: PathBuf,
    /// A file whose appearance is an operator stop.
    pub stop_file: Option<PathBuf>,
    /// The velocity estimator's filter weight (`[twin] estimator_alpha`: the twin's setting).
    pub estimator_alpha: f64,
    /// The policy's hash and the verdict it runs under ([`crate::approval::check`]), for the log.
    pub policy: Option<anybipe_eval::PolicyRecord>,
    /// The operator's device when each step waits for a press (damping until "start", the
    /// default pose held until "go"; its stop and its loss stop the robot). Then `duration_s`
    /// counts from the policy's start. `None`: the steps follow the timer.
    pub operator: Option<crate::commands::LiveCommands>,
}

/// Percentiles of a list of durations (s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spread {
    pub median: f64,
    pub p99: f64,
    pub max: f64,
}

impl Spread {
    /// Of `v` (empty: zeros).
    pub fn of(mut v: Vec<f64>) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Self {
            median: at(0.5),
            p99: at(0.99),
            max: v[v.len() - 1],
        }
    }
}

/// What a deployment did.
#[derive(Debug, Clone)]
pub struct DeployReport {
    pub log: PathBuf,
    /// Control steps run, and those whose deadline passed before the step was done.
    pub steps: usize,
    pub missed_deadlines: usize,
    pub period_s: f64,
    /// Wake-up lateness against each step's planned start (s), and the policy's inference time.
    pub jitter: Spread,
    pub inference: Spread,
    /// Every mode change and the fault that stopped the robot, if one did.
    pub transitions: Vec<Transition>,
    pub fault: Option<Fault>,
    /// The largest change of a joint target between two control steps while ramping (rad).
    pub largest_ramp_step: f64,
    /// The operator's presses: time and what the log's `press` event says.
    pub presses: Vec<(f64, String)>,
}

/// Runs `policy` on `robot` under the supervisor until `opts.duration_s` has passed or the
/// supervisor stopped it; the robot is left in damping either way.
pub fn deploy(
    task: &TaskConfig,
    model: &RobotModel,
    policy: &OnnxPolicy,
    robot: &mut dyn Robot,
    cfg: &DeployConfig,
    opts: &DeployOptions,
) -> Result<DeployReport, DeployError> {
    let dt = task.policy_dt();
    let period = Duration::from_secs_f64(dt);
    let mut builder = ObservationBuilder::new(task, model, policy, dt, opts.estimator_alpha)?;
    let joints = Joints::of(model, cfg.soft_limit, cfg.target_limit);
    let mut sup = Supervisor::new(cfg.clone(), joints.clone(), task.terminations.max_tilt);
    if opts.operator.is_some() {
        sup = sup.with_confirmation();
    }
    let clip_act = task.env.clip_actions as f32;
    let scale = model.action_scale;
    let meta = Meta {
        schema_version: anybipe_eval::tracker::SCHEMA_VERSION,
        robot: model.robot.name.clone(),
        source: format!("deploy:{}", robot.name()),
        joint_names: joints.names.clone(),
        feet: model.robot.feet.clone(),
        control_dt: dt,
        policy: opts.policy.clone(),
    };
    let mut log = TrackerWriter::create(&opts.log, &meta)?;
    // The robot in 3-D for Foxglove, posed from what it measures.
    let mut poser = anybipe_eval::foxglove::Measured::new(model, dt);
    log.scene(poser.scene())?;
    // Wait for the first state; nothing is sent before it.
    let start = Instant::now();
    let first = loop {
        if let Some(s) = robot.latest()? {
            break s;
        }
        if start.elapsed().as_secs_f64() > cfg.wait_s {
            return Err(DeployError::NoState {
                robot: robot.name(),
                waited_s: cfg.wait_s,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    // A second robot on the domain shows up within discovery: listen a little longer before
    // the first command, and refuse if the states are not one robot's.
    let settle = Instant::now();
    let mut first = first;
    while settle.elapsed() < robot.source_settle() {
        if let Some(s) = robot.latest()? {
            first = s;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    if let Err(cause) = robot.one_source() {
        return Err(DeployError::Robot {
            robot: robot.name(),
            message: format!("{cause}; nothing was sent"),
        });
    }
    let mut state: RobotState = first;
    let mut obs = vec![0.0f32; builder.len()];
    let mut out = Vec::new();
    let (mut jitter, mut inference) = (Vec::new(), Vec::new());
    let mut missed = 0usize;
    let mut logged = 0usize;
    let mut policy_since: Option<f64> = None;
    let mut last_flush = 0.0f64;
    let mut largest_ramp_step: f64 = 0.0;
    let mut prev_ramp: Option<Vec<f64>> = None;
    let mut steps = 0usize;
    let mut presses: Vec<(f64, String)> = Vec::new();
    let mut t_last = 0.0f64;
    let origin = Instant::now();
    let mut next = origin;
    // Any error inside the loop ends it, but only after the robot was sent damping below.
    macro_rules! attempt {
        ($e:expr) => {
            match $e {
                Ok(v) => v,
                Err(e) => break Err(DeployError::from(e)),
            }
        };
    }
    let ended: Result<(), DeployError> = loop {
        // The step's planned time: the supervisor, the policy's clock and the log all count in
        // control periods (a late step is counted as a missed deadline, not lived as a jump).
        let t = steps as f64 * dt;
        // With an operator the run's length is the policy's: the waiting is the operator's.
        let run_t = match (&opts.operator, policy_since) {
            (Some(_), Some(p)) => t - p,
            (Some(_), None) => 0.0,
            (None, _) => t,
        };
        if run_t >= opts.duration_s {
            sup.finish(t);
        }
        if let Some(op) = &opts.operator {
            let mut notes = Vec::new();
            for (p, how) in op.take_presses() {
                let mode = sup.mode();
                notes.push(if sup.press(p) {
                    format!("{} ({how})", p.name())
                } else {
                    format!("{} ({how}) not taken in {}", p.name(), mode.name())
                });
            }
            presses.extend(notes.iter().map(|n| (t, n.clone())));
            attempt!(notes.into_iter().try_for_each(|note| log.event(&Event {
                t,
                kind: EventKind::Press,
                note,
            })));
            if let Err(f) = op.poll() {
                sup.stop(t, f);
            }
        }
        if let Some(s) = attempt!(robot.latest()) {
            state = s;
        }
        if let Err(cause) = robot.one_source()
            && sup.mode() != Mode::Stopped
        {
            sup.stop(t, Fault::StateSources { cause });
        }
        if opts.stop_file.as_deref().is_some_and(Path::exists) {
            sup.stop(
                t,
                Fault::OperatorStop {
                    how: "stop file".into(),
                },
            );
        }
        if let Some(how) = crate::runtime::interrupted() {
            sup.stop(t, Fault::OperatorStop { how: how.into() });
        }
        // The command source is polled in every mode: a live one lost during the ramp is a
        // fault too (any doubt means damping).
        let tp = policy_since.map_or(0.0, |p| t - p);
        let cmd = match opts.commands.poll(tp) {
            Ok(c) => c,
            Err(f) => {
                sup.stop(t, f);
                [0.0; 3]
            }
        };
        let mode = sup.update(t, Some(&state));
        let mut action = vec![0.0f32; joints.names.len()];
        let targets = if mode == Mode::Policy {
            if policy_since.is_none() {
                robot.policy_started();
            }
            // The policy's clock starts at its first step (the command above was polled at 0).
            let tp = t - *policy_since.get_or_insert(t);
            let m = Measurement {
                quat: state.quat,
                gyro: state.gyro,
                acc: state.acc,
                joint_pos: &state.joint_pos,
                joint_vel: &state.joint_vel,
                foot_contacts: state.foot_contacts.as_deref(),
            };
            builder.build(&m, cmd, tp, &mut obs);
            let t0 = Instant::now();
            if let Err(e) = policy.run(&obs, 1, &mut out) {
                sup.stop(
                    t,
                    Fault::PolicyFailed {
                        message: e.to_string(),
                    },
                );
                out.clear();
            }
            inference.push(t0.elapsed().as_secs_f64());
            // NaN passes the clamp as NaN: the supervisor sees it.
            action = out.iter().map(|a| a.clamp(-clip_act, clip_act)).collect();
            builder.set_last_action(&action);
            (!out.is_empty()).then(|| {
                joints
                    .default
                    .iter()
                    .zip(&action)
                    .map(|(d, a)| d + scale * f64::from(*a))
                    .collect::<Vec<f64>>()
            })
        } else {
            None
        };
        let motor = sup.command(t, &state, targets.as_deref());
        if let Some(c) = &motor {
            attempt!(robot.send(c));
            if sup.mode() == Mode::Ramp {
                if let Some(p) = &prev_ramp {
                    for (a, b) in c.q.iter().zip(p) {
                        largest_ramp_step = largest_ramp_step.max((a - b).abs());
                    }
                }
                prev_ramp = Some(c.q.clone());
                // The log's action is what the targets mean in the policy's units.
                for (i, q) in c.q.iter().enumerate() {
                    action[i] = ((q - joints.default[i]) / scale) as f32;
                }
            }
        }
        let policy_cmd = if policy_since.is_some() {
            cmd
        } else {
            [0.0; 3]
        };
        attempt!(log.step(&StepRecord {
            t,
            imu: Imu {
                quat: state.quat,
                gyro: state.gyro,
                acc: state.acc,
            },
            joint_pos: state.joint_pos.clone(),
            joint_vel: state.joint_vel.clone(),
            joint_torque: state.joint_torque.clone(),
            command: policy_cmd,
            action: action.iter().map(|a| f64::from(*a)).collect(),
            foot_contacts: state.foot_contacts.clone(),
            foot_forces: None,
        }));
        let tf = poser.transforms(t, state.quat, state.acc, &state.joint_pos);
        attempt!(log.transforms(t, &tf));
        let events = sup.transitions()[logged..]
            .iter()
            .try_for_each(|tr| log.event(&event_of(tr)));
        attempt!(events);
        logged = sup.transitions().len();
        if t - last_flush >= 1.0 {
            attempt!(log.flush());
            last_flush = t;
        }
        steps += 1;
        t_last = t;
        if sup.mode() == Mode::Stopped {
            break Ok(());
        }
        next += period;
        let now = Instant::now();
        if now > next {
            missed += 1;
            jitter.push((now - next).as_secs_f64());
            // Late: the next step starts now, the schedule is not caught up in a burst.
            next = now;
        } else {
            std::thread::sleep(next - now);
            jitter.push(Instant::now().saturating_duration_since(next).as_secs_f64());
        }
    };
    // Damping for good: send it a few more periods so the robot holds it (after an error too).
    if ended.is_err() {
        sup.finish(t_last + dt);
    }
    for _ in 0..3 {
        if let Some(c) = sup.command(t_last + dt, &state, None) {
            let _ = robot.send(&c);
        }
        std::thread::sleep(period);
    }
    ended?;
    // The log's end: one period after its last step (what F and SA take as its planned length).
    let t_end = t_last + dt;
    let end = match sup.fault() {
        Some(Fault::OperatorStop { how }) => Event {
            t: t_end,
            kind: EventKind::OperatorStop,
            note: how.clone(),
        },
        Some(f) => Event {
            t: t_end,
            kind: EventKind::OperatorStop,
            note: format!("the supervisor stopped the robot: {f}"),
        },
        None => Event {
            t: t_end,
            kind: EventKind::End,
            note: String::new(),
        },
    };
    log.event(&end)?;
    let log = log.finish()?;
    Ok(DeployReport {
        log,
        steps,
        missed_deadlines: missed,
        period_s: dt,
        jitter: Spread::of(jitter),
        inference: Spread::of(inference),
        transitions: sup.transitions().to_vec(),
        fault: sup.fault().cloned(),
        largest_ramp_step,
        presses,
    })
}

/// A transition as a log event: the policy's start, or the supervisor's mode change (a fault's
/// cause and size in the note).
fn event_of(tr: &Transition) -> Event {
    let note = match &tr.fault {
        Some(f) => format!("{} -> {}: {f}", tr.from.name(), tr.to.name()),
        None => format!("{} -> {}", tr.from.name(), tr.to.name()),
    };
    let kind = if tr.to == Mode::Policy {
        EventKind::Start
    } else {
        EventKind::Mode
    };
    Event {
        t: tr.t,
        kind,
        note,
    }
}

/// The first signal [`catch_interrupt`] caught (0: none).
static INTERRUPTED: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

/// How an operator stopped the run by a signal, if one did (after [`catch_interrupt`]): "Ctrl-C"
/// for SIGINT, "SIGTERM" for SIGTERM.
pub fn interrupted() -> Option<&'static str> {
    match INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
        0 => None,
        libc::SIGTERM => Some("SIGTERM"),
        _ => Some("Ctrl-C"),
    }
}

/// Marks Ctrl-C (SIGINT) and SIGTERM (`timeout`, systemd, a scheduler) as an operator stop
/// instead of ending the process: the runtime then sends damping and closes its log. However many
/// copies arrive (`timeout` signals the process and then its process group; an operator presses
/// Ctrl-C again), they are one stop and none ends the process: on a robot, damping comes first
/// (issue 28). Only SIGKILL or SIGQUIT end it at once.
pub fn catch_interrupt() {
    extern "C" fn on_signal(signal: libc::c_int) {
        // The first signal names the stop; later copies change nothing.
        let _ = INTERRUPTED.compare_exchange(
            0,
            signal,
            std::sync::atomic::Ordering::SeqCst,
            std::sync::atomic::Ordering::SeqCst,
        );
    }
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only touches an atomic, which is async-signal-safe; glibc's
        // signal(2) keeps the handler installed (BSD semantics), so every copy reaches it.
        unsafe {
            libc::signal(
                signal,
                on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    }
}
