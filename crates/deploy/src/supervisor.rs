//! The safety supervisor: a state machine the runtime consults every control step. Wait for
//! state -> damping -> a ramp from the measured pose to the default pose (every target step
//! bounded) -> the policy -> back to damping on any fault, for good. With the operator's
//! confirmation (the default on a real robot), damping lasts until a "start" press and the
//! default pose is held, the policy off, until a "go" press. Any doubt means damping:
//! state older than the watchdog, a NaN action, a joint past its soft limit, a tilt past the
//! limit, an operator's stop, a live command source gone silent. Every transition is recorded
//! with its time and, for a fault, why and by how much.
use crate::config::DeployConfig;
use crate::robot::{MotorCommand, RobotState};
use anybipe_eval::estimator::tilt;

/// What the robot is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// No state yet: nothing is sent.
    WaitState,
    /// kp = 0, kd > 0: the joints are damped, nothing is driven.
    Damping,
    /// Moving the joint targets from the measured pose to the default pose.
    Ramp,
    /// Holding the default pose with the policy off, until the operator's "go".
    Hold,
    /// The policy drives the joints.
    Policy,
    /// Damping for good, after a fault or at the end.
    Stopped,
}

impl Mode {
    /// Lower-case name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Mode::WaitState => "wait_state",
            Mode::Damping => "damping",
            Mode::Ramp => "ramp",
            Mode::Hold => "hold",
            Mode::Policy => "policy",
            Mode::Stopped => "stopped",
        }
    }
}

/// An operator's press that moves a confirmed sequence on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Press {
    /// From damping to the ramp towards the default pose.
    Start,
    /// From holding the default pose to the policy.
    Go,
}

impl Press {
    /// Lower-case name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Press::Start => "start",
            Press::Go => "go",
        }
    }
}

/// Why the supervisor stopped the robot.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// The newest state is this old (s): the robot (or the link) went silent.
    StaleState { age_s: f64, limit_s: f64 },
    /// The policy's action for this joint was NaN or infinite.
    NonFiniteAction { joint: String },
    /// A measured joint position outside its soft limits.
    SoftLimit {
        joint: String,
        q: f64,
        lo: f64,
        hi: f64,
    },
    /// The base tilted past the limit (rad).
    Tilt { tilt: f64, limit: f64 },
    /// The policy could not be run (inference failed).
    PolicyFailed { message: String },
    /// An operator stopped the robot (Ctrl-C or SIGTERM, the stop file, a key, a gamepad button).
    OperatorStop { how: String },
    /// The live command source went silent (the keyboard's input closed, the gamepad gone).
    CommandLost { source: String, cause: String },
    /// The states stopped being one robot's (two writers of the state topic, a tick that went
    /// back): the checks would read another robot.
    StateSources { cause: String },
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::StaleState { age_s, limit_s } => write!(
                f,
                "stale state: the newest state is {:.0} ms old (watchdog {:.0} ms)",
                age_s * 1e3,
                limit_s * 1e3
            ),
            Fault::NonFiniteAction { joint } => {
                write!(f, "the policy's action for `{joint}` is not finite")
            }
            Fault::SoftLimit { joint, q, lo, hi } => write!(
                f,
                "`{joint}` at {q:.3} rad is past its soft limits [{lo:.3}, {hi:.3}] by {:.3} rad",
                if *q < *lo { lo - q } else { q - hi }
            ),
            Fault::Tilt { tilt, limit } => write!(
                f,
                "the base tilted {tilt:.2} rad, past the limit {limit:.2} rad by {:.2}",
                tilt - limit
            ),
            Fault::PolicyFailed { message } => write!(f, "the policy failed: {message}"),
            Fault::OperatorStop { how } => write!(f, "operator stop ({how})"),
            Fault::CommandLost { source, cause } => {
                write!(f, "the {source} command source went silent: {cause}")
            }
            Fault::StateSources { cause } => write!(f, "not one robot's state: {cause}"),
        }
    }
}

/// One change of mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// Seconds since the runtime started.
    pub t: f64,
    pub from: Mode,
    pub to: Mode,
    pub fault: Option<Fault>,
}

/// The robot's joints as the supervisor needs them (policy order).
#[derive(Debug, Clone, PartialEq)]
pub struct Joints {
    pub names: Vec<String>,
    /// Soft limits (a measured joint past them is a fault).
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Where targets are clamped.
    pub target_lo: Vec<f64>,
    pub target_hi: Vec<f64>,
    /// The default pose and the PD gains of the robot file.
    pub default: Vec<f64>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
}

impl Joints {
    /// From the robot's model: soft limits at `soft` of each range about its middle, targets
    /// clamped at `target` of it.
    pub fn of(robot: &anybipe_sim::RobotModel, soft: f64, target: f64) -> Self {
        let j = &robot.joints;
        let mid = |r: [f64; 2]| 0.5 * (r[0] + r[1]);
        let half = |r: [f64; 2], s: f64| 0.5 * (r[1] - r[0]) * s;
        Self {
            names: j.iter().map(|j| j.name.clone()).collect(),
            lo: j
                .iter()
                .map(|j| mid(j.range) - half(j.range, soft))
                .collect(),
            hi: j
                .iter()
                .map(|j| mid(j.range) + half(j.range, soft))
                .collect(),
            target_lo: j
                .iter()
                .map(|j| mid(j.range) - half(j.range, target))
                .collect(),
            target_hi: j
                .iter()
                .map(|j| mid(j.range) + half(j.range, target))
                .collect(),
            default: j.iter().map(|j| j.default).collect(),
            kp: j.iter().map(|j| j.kp).collect(),
            kd: j.iter().map(|j| j.kd).collect(),
        }
    }
}

/// The state machine.
pub struct Supervisor {
    cfg: DeployConfig,
    joints: Joints,
    max_tilt: f64,
    mode: Mode,
    since: f64,
    /// The ramp's start pose and the targets sent last.
    ramp_from: Vec<f64>,
    targets: Vec<f64>,
    /// The newest state's sequence and when it was first seen.
    seq: Option<(u64, f64)>,
    fault: Option<Fault>,
    transitions: Vec<Transition>,
    /// Whether each step waits for the operator, and the presses accepted so far.
    confirm: bool,
    started: bool,
    go: bool,
}

impl Supervisor {
    /// A supervisor for `joints`, the tilt limit `max_tilt` (rad) unless `[deploy] max_tilt` sets one.
    pub fn new(cfg: DeployConfig, joints: Joints, max_tilt: f64) -> Self {
        let max_tilt = if cfg.max_tilt > 0.0 {
            cfg.max_tilt
        } else {
            max_tilt
        };
        Self {
            cfg,
            targets: joints.default.clone(),
            ramp_from: joints.default.clone(),
            joints,
            max_tilt,
            mode: Mode::WaitState,
            since: 0.0,
            seq: None,
            fault: None,
            transitions: Vec::new(),
            confirm: false,
            started: false,
            go: false,
        }
    }

    /// The operator confirms each step: damping until [`Press::Start`], then the ramp, then the
    /// default pose held until [`Press::Go`], then the policy.
    pub fn with_confirmation(mut self) -> Self {
        self.confirm = true;
        self
    }

    /// An operator's press; `false` when the present mode does not take it (a "go" before the
    /// default pose is held, a "start" twice), and it changes nothing.
    pub fn press(&mut self, p: Press) -> bool {
        let taken = match p {
            Press::Start => self.mode == Mode::Damping && !self.started,
            Press::Go => self.mode == Mode::Hold && !self.go,
        };
        if taken {
            match p {
                Press::Start => self.started = true,
                Press::Go => self.go = true,
            }
        }
        taken
    }

    /// The mode now.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The fault that stopped the robot, if one did.
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// Every transition so far, in order.
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    fn enter(&mut self, t: f64, to: Mode, fault: Option<Fault>) {
        if self.mode == to || self.mode == Mode::Stopped {
            return;
        }
        self.transitions.push(Transition {
            t,
            from: self.mode,
            to,
            fault: fault.clone(),
        });
        if fault.is_some() {
            self.fault = fault;
        }
        self.mode = to;
        self.since = t;
    }

    /// Stops the robot for `fault` (damping for good).
    pub fn stop(&mut self, t: f64, fault: Fault) {
        self.enter(t, Mode::Stopped, Some(fault));
    }

    /// The planned end: damping for good, without a fault.
    pub fn finish(&mut self, t: f64) {
        self.enter(t, Mode::Stopped, None);
    }

    /// One control step at time `t` (s since start) with the robot's newest state: advances the
    /// machine and checks every fault the state can show. Returns the mode to act in.
    pub fn update(&mut self, t: f64, state: Option<&RobotState>) -> Mode {
        let Some(s) = state else {
            return self.mode;
        };
        // Watchdog: how long the newest state has stood still.
        match self.seq {
            Some((seq, at)) if seq == s.sequence => {
                let age = t - at;
                if age > self.cfg.watchdog_s && self.mode != Mode::Stopped {
                    self.stop(
                        t,
                        Fault::StaleState {
                            age_s: age,
                            limit_s: self.cfg.watchdog_s,
                        },
                    );
                }
            }
            _ => self.seq = Some((s.sequence, t)),
        }
        match self.mode {
            Mode::WaitState => self.enter(t, Mode::Damping, None),
            Mode::Damping
                if t - self.since >= self.cfg.damping_s && (!self.confirm || self.started) =>
            {
                self.ramp_from = s.joint_pos.clone();
                self.targets = s.joint_pos.clone();
                self.enter(t, Mode::Ramp, None);
            }
            Mode::Ramp => {
                let done = t - self.since >= self.cfg.ramp_s
                    && self
                        .targets
                        .iter()
                        .zip(&self.joints.default)
                        .all(|(a, b)| (a - b).abs() < 1e-9);
                if done {
                    let next = if self.confirm {
                        Mode::Hold
                    } else {
                        Mode::Policy
                    };
                    self.enter(t, next, None);
                }
            }
            Mode::Hold if self.go => self.enter(t, Mode::Policy, None),
            _ => {}
        }
        if matches!(self.mode, Mode::Ramp | Mode::Hold | Mode::Policy) {
            let tl = tilt(s.quat);
            if tl > self.max_tilt {
                self.stop(
                    t,
                    Fault::Tilt {
                        tilt: tl,
                        limit: self.max_tilt,
                    },
                );
            }
        }
        if self.mode == Mode::Policy {
            let j = &self.joints;
            if let Some(i) = (0..j.names.len())
                .find(|&i| !(s.joint_pos[i] >= j.lo[i] && s.joint_pos[i] <= j.hi[i]))
            {
                self.stop(
                    t,
                    Fault::SoftLimit {
                        joint: j.names[i].clone(),
                        q: s.joint_pos[i],
                        lo: j.lo[i],
                        hi: j.hi[i],
                    },
                );
            }
        }
        self.mode
    }

    /// The command of the current mode at `t`: damping at the measured pose, the next ramp
    /// target, or the policy's targets (`policy`, in Policy mode; a non-finite one stops the
    /// robot here), clamped inside the soft limits. `None` while waiting for state.
    pub fn command(
        &mut self,
        t: f64,
        state: &RobotState,
        policy: Option<&[f64]>,
    ) -> Option<MotorCommand> {
        if self.mode == Mode::Policy {
            match policy {
                Some(p) => {
                    if let Some(i) = p.iter().position(|x| !x.is_finite()) {
                        let joint = self.joints.names[i].clone();
                        self.stop(t, Fault::NonFiniteAction { joint });
                    } else {
                        self.targets = p.to_vec();
                    }
                }
                None => self.stop(
                    t,
                    Fault::NonFiniteAction {
                        joint: "(no action)".into(),
                    },
                ),
            }
        }
        let j = &self.joints;
        match self.mode {
            Mode::WaitState => None,
            Mode::Damping | Mode::Stopped => {
                let kd: Vec<f64> = j.kd.iter().map(|k| k * self.cfg.damping_kd_scale).collect();
                Some(MotorCommand::damping(&state.joint_pos, &kd))
            }
            Mode::Ramp => {
                let a = ((t - self.since) / self.cfg.ramp_s).clamp(0.0, 1.0);
                let step = self.cfg.ramp_max_step;
                for i in 0..self.targets.len() {
                    let goal = self.ramp_from[i] + (j.default[i] - self.ramp_from[i]) * a;
                    let d = (goal - self.targets[i]).clamp(-step, step);
                    self.targets[i] += d;
                }
                Some(MotorCommand::position(self.targets.clone(), &j.kp, &j.kd))
            }
            // The ramp ended on the default pose: hold its targets.
            Mode::Hold => Some(MotorCommand::position(self.targets.clone(), &j.kp, &j.kd)),
            Mode::Policy => {
                let q = (0..self.targets.len())
                    .map(|i| self.targets[i].clamp(j.target_lo[i], j.target_hi[i]))
                    .collect();
                Some(MotorCommand::position(q, &j.kp, &j.kd))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joints() -> Joints {
        Joints {
            names: vec!["a".into(), "b".into()],
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
            target_lo: vec![-0.9, -0.9],
            target_hi: vec![0.9, 0.9],
            default: vec![0.0, 0.5],
            kp: vec![20.0, 20.0],
            kd: vec![0.5, 0.5],
        }
    }

    fn state(seq: u64, q: [f64; 2]) -> RobotState {
        RobotState {
            sequence: seq,
            quat: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0; 3],
            acc: None,
            joint_pos: q.to_vec(),
            joint_vel: vec![0.0; 2],
            joint_torque: vec![0.0; 2],
            foot_contacts: None,
        }
    }

    fn cfg() -> DeployConfig {
        DeployConfig {
            damping_s: 0.1,
            ramp_s: 0.5,
            ramp_max_step: 0.02,
            ..DeployConfig::default()
        }
    }

    /// Steps the machine at 50 Hz with a fresh state each step; returns the modes seen.
    fn run_to_policy(s: &mut Supervisor, q: [f64; 2]) -> (Vec<Mode>, f64) {
        let mut modes = Vec::new();
        let mut largest_step: f64 = 0.0;
        let mut prev: Option<Vec<f64>> = None;
        for k in 0..200u64 {
            let t = k as f64 * 0.02;
            let st = state(k + 1, q);
            let m = s.update(t, Some(&st));
            modes.push(m);
            if let Some(c) = s.command(t, &st, Some(&[0.0, 0.5])) {
                if m == Mode::Ramp {
                    if let Some(p) = &prev {
                        for (a, b) in c.q.iter().zip(p) {
                            largest_step = largest_step.max((a - b).abs());
                        }
                    }
                    prev = Some(c.q.clone());
                }
                if m == Mode::Damping {
                    assert!(c.kp.iter().all(|k| *k == 0.0) && c.kd.iter().all(|k| *k > 0.0));
                }
            }
            if m == Mode::Policy {
                break;
            }
        }
        (modes, largest_step)
    }

    #[test]
    fn it_waits_damps_ramps_with_bounded_steps_then_hands_over() {
        let mut s = Supervisor::new(cfg(), joints(), 0.8);
        assert_eq!(s.update(0.0, None), Mode::WaitState);
        // Far from the default pose: the ramp is bounded by ramp_max_step, not by its duration.
        let (modes, largest) = run_to_policy(&mut s, [0.9, -0.9]);
        assert_eq!(modes[0], Mode::Damping);
        assert!(modes.contains(&Mode::Ramp));
        assert_eq!(*modes.last().unwrap(), Mode::Policy);
        assert!(largest <= 0.02 + 1e-12 && largest > 0.019, "{largest}");
        let names: Vec<_> = s.transitions().iter().map(|t| t.to.name()).collect();
        assert_eq!(names, ["damping", "ramp", "policy"]);
    }

    #[test]
    fn with_confirmation_each_step_waits_for_the_operator_and_out_of_order_presses_change_nothing()
    {
        let mut s = Supervisor::new(cfg(), joints(), 0.8).with_confirmation();
        let step = |s: &mut Supervisor, k: u64| {
            let st = state(k + 1, [0.0, 0.5]);
            let m = s.update(k as f64 * 0.02, Some(&st));
            let c = s.command(k as f64 * 0.02, &st, Some(&[0.3, 0.3]));
            (m, c.unwrap())
        };
        // Long past damping_s, still damping: no "start" yet. A "go" now is not taken.
        for k in 0..50 {
            assert_eq!(step(&mut s, k).0, Mode::Damping);
        }
        assert!(!s.press(Press::Go));
        assert_eq!(step(&mut s, 50).0, Mode::Damping);
        assert!(s.press(Press::Start));
        assert!(!s.press(Press::Start), "a second start is not taken");
        // The ramp, then the default pose held with the policy off, however long.
        let mut k = 51;
        while step(&mut s, k).0 == Mode::Ramp {
            k += 1;
        }
        for _ in 0..100 {
            let (m, c) = step(&mut s, k);
            assert_eq!(m, Mode::Hold);
            assert_eq!(
                c.q,
                [0.0, 0.5],
                "the default pose, not the policy's targets"
            );
            assert!(c.kp.iter().all(|kp| *kp > 0.0));
            k += 1;
        }
        assert!(s.press(Press::Go));
        let (m, c) = step(&mut s, k);
        assert_eq!(m, Mode::Policy);
        assert_eq!(c.q, [0.3, 0.3]);
        let names: Vec<_> = s.transitions().iter().map(|t| t.to.name()).collect();
        assert_eq!(names, ["damping", "ramp", "hold", "policy"]);
        // A stop while holding is damping for good, as anywhere.
        let mut s = Supervisor::new(cfg(), joints(), 0.8).with_confirmation();
        step(&mut s, 0);
        s.press(Press::Start);
        let mut k = 1;
        while step(&mut s, k).0 != Mode::Hold {
            k += 1;
        }
        s.stop(
            k as f64 * 0.02,
            Fault::OperatorStop {
                how: "the space key".into(),
            },
        );
        assert_eq!(step(&mut s, k + 1).0, Mode::Stopped);
        assert!(!s.press(Press::Go));
    }

    #[test]
    fn every_fault_means_damping_for_good_and_says_why() {
        // A NaN action.
        let mut s = Supervisor::new(cfg(), joints(), 0.8);
        run_to_policy(&mut s, [0.0, 0.5]);
        let st = state(1000, [0.0, 0.5]);
        s.update(10.0, Some(&st));
        let c = s.command(10.0, &st, Some(&[f64::NAN, 0.0])).unwrap();
        assert_eq!(s.mode(), Mode::Stopped);
        assert!(c.kp.iter().all(|k| *k == 0.0));
        assert!(s.fault().unwrap().to_string().contains("`a`"));
        // Once stopped, nothing brings it back.
        s.update(10.02, Some(&state(1001, [0.0, 0.5])));
        assert_eq!(s.mode(), Mode::Stopped);

        // A joint past its soft limit, by how much.
        let mut s = Supervisor::new(cfg(), joints(), 0.8);
        run_to_policy(&mut s, [0.0, 0.5]);
        s.update(10.0, Some(&state(1000, [1.2, 0.5])));
        let f = s.fault().unwrap().to_string();
        assert!(f.contains("`a` at 1.200") && f.contains("by 0.200"), "{f}");

        // A state that stops changing: the watchdog.
        let mut s = Supervisor::new(cfg(), joints(), 0.8);
        run_to_policy(&mut s, [0.0, 0.5]);
        let st = state(5000, [0.0, 0.5]);
        s.update(10.0, Some(&st));
        s.update(10.05, Some(&st));
        assert_eq!(s.mode(), Mode::Policy, "within the watchdog");
        s.update(10.2, Some(&st));
        assert!(matches!(s.fault(), Some(Fault::StaleState { .. })));

        // Tilt.
        let mut s = Supervisor::new(cfg(), joints(), 0.5);
        run_to_policy(&mut s, [0.0, 0.5]);
        let mut st = state(6000, [0.0, 0.5]);
        let a: f64 = 0.6;
        st.quat = [(a / 2.0).cos(), (a / 2.0).sin(), 0.0, 0.0];
        s.update(10.0, Some(&st));
        assert!(
            matches!(s.fault(), Some(Fault::Tilt { .. })),
            "{:?}",
            s.fault()
        );
    }
}
