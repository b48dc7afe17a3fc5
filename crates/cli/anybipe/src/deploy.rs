//! `anybipe deploy`: an exported policy on a robot under the safety supervisor, logged with the
//! state tracker (`anybipe eval --log` reads the log).
use anybipe_deploy::commands::{self, KEYBOARD_HELP, Ranges, RawTerminal};
use anybipe_deploy::sim::{SimRobot, StartPose};
use anybipe_deploy::{Commands, DeployConfig, DeployOptions, deploy};
use anybipe_eval::TwinConfig;
use anybipe_eval::config::Segment;
use anybipe_policy::OnnxPolicy;
use anybipe_sim::{RobotModel, TaskConfig, Terrain};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::path::PathBuf;

/// Arguments of `anybipe deploy`.
#[derive(clap::Args)]
pub struct DeployArgs {
    /// The policy (ONNX, as `anybipe train` exports it). It runs only if its evaluation says SA
    /// approved this very file (not red, and the SHA-256 it recorded is this file's).
    policy: PathBuf,
    /// The policy's evaluation: an `anybipe eval --out` folder or its `evaluation.json`
    /// (default: `evaluation.json` beside the policy, as in a run's `best/`).
    #[arg(long)]
    evaluation: Option<PathBuf>,
    /// Run a policy that SA did not approve (red, or no evaluation of this file): for bench
    /// tests and simulators only. The log records it as unapproved.
    #[arg(long)]
    unapproved: bool,
    /// Every step waits for the operator (the default with `--robot unitree`): damping until
    /// "start" (the r key, gamepad Start), the ramp, the default pose held with the policy off
    /// until "go" (the g key, gamepad A), then the policy; `--duration` then counts from "go".
    /// Presses come from the `--commands` device, or the keyboard with a schedule.
    #[arg(long, conflicts_with = "no_confirm")]
    confirm: bool,
    /// Follow the timer instead (the default with `--robot sim`; tests and stand-ins).
    #[arg(long)]
    no_confirm: bool,
    /// Task file: observation layout, policy rate, [deploy] (the supervisor's thresholds) and
    /// [twin] (the velocity estimator's setting, and the world of `--robot sim`).
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    task: PathBuf,
    /// The robot: `sim` (the twin's world in-process, through the same runtime: a dry run) or
    /// `unitree` (Unitree SDK2's DDS topics rt/lowstate and rt/lowcmd; the robot file's
    /// [unitree] table maps joints to motors).
    #[arg(long, default_value = "sim")]
    robot: String,
    /// `--robot unitree`: the network interface the robot is on (`lo` for a simulator here).
    #[arg(long, default_value = "lo")]
    interface: String,
    /// `--robot unitree`: the DDS domain (the robot's is 0; Unitree's simulators use 1).
    #[arg(long, default_value_t = 0)]
    domain: u16,
    /// Velocity commands: `keyboard` (stdin; w/s, a/d, q/e step the command, space stops),
    /// `gamepad` (Linux joystick device, `[deploy.gamepad]`), or a schedule file (TOML,
    /// `[[segment]] duration_s = 5.0, command = [vx, vy, yaw_rate]`, from the policy's start);
    /// default: the task's twin schedule. A live source that goes silent stops the robot.
    #[arg(long)]
    commands: Option<String>,
    /// `--commands gamepad`: the joystick device (default: `[deploy.gamepad] device`).
    #[arg(long)]
    gamepad: Option<PathBuf>,
    /// Seconds to run in all (waiting, damping and the ramp included).
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
    /// The state-tracker log to write (MCAP).
    #[arg(long, default_value = "runs/deploy/run.mcap")]
    log: PathBuf,
    /// A file whose appearance stops the robot (damping), like Ctrl-C.
    #[arg(long)]
    stop_file: Option<PathBuf>,
    /// `--robot sim` only: start with every joint this far (rad) from its default pose, towards
    /// the middle of its range, to watch the ramp.
    #[arg(long, default_value_t = 0.0)]
    sim_start_offset: f64,
}

/// A schedule file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Schedule {
    segment: Vec<Segment>,
}

/// Runs `anybipe deploy`.
pub fn run(args: DeployArgs) -> Result<()> {
    let path = crate::simulate::resolve(&args.task);
    let (task, robot_cfg) = TaskConfig::load(&path)?;
    let cfg = DeployConfig::from_task(&path, task.deploy.as_ref())?;
    let twin = TwinConfig::from_task(&path, task.twin.as_ref())?;
    let approval =
        anybipe_deploy::approval::check(&args.policy, args.evaluation.as_deref(), args.unapproved)?;
    if approval.record.unapproved.is_some() {
        eprintln!("WARNING: {}", approval.describe());
    } else {
        println!("{}", approval.describe());
    }
    for line in &approval.failed {
        println!("  SA: {line}");
    }
    let policy = OnnxPolicy::load(&args.policy)?;
    let ranges = Ranges::of(&task);
    let mut _raw = None;
    let commands = match args.commands.as_deref() {
        Some("keyboard") => {
            _raw = RawTerminal::enter();
            println!("commands from the keyboard; {KEYBOARD_HELP}");
            Commands::Live(commands::keyboard(
                std::io::stdin(),
                ranges,
                cfg.keyboard_step,
            ))
        }
        Some("gamepad") => {
            let device = args.gamepad.clone().unwrap_or(cfg.gamepad.device.clone());
            let file = std::fs::File::open(&device)
                .with_context(|| format!("--commands gamepad: opening {}", device.display()))?;
            println!(
                "commands from the gamepad {} (stop: button {:?})",
                device.display(),
                cfg.gamepad.stop_buttons
            );
            Commands::Live(commands::gamepad(file, ranges, cfg.gamepad.clone()))
        }
        Some(file) => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("reading --commands {file}"))?;
            let s: Schedule = toml::from_str(&text).with_context(|| {
                format!("--commands {file}: not a schedule (nor `keyboard`, `gamepad`)")
            })?;
            Commands::Schedule(s.segment)
        }
        None => {
            let track = [1.0f64.min(task.commands.lin_vel_x[1]).max(0.0), 0.0, 0.0];
            Commands::Schedule(twin.schedule_or(track))
        }
    };
    let confirm = args.confirm || (!args.no_confirm && args.robot == "unitree");
    let operator = match (&commands, confirm) {
        (_, false) => None,
        (Commands::Live(l), true) => Some(l.clone()),
        (Commands::Schedule(_), true) => {
            // The schedule drives the velocity; the keyboard only confirms and stops.
            _raw = RawTerminal::enter();
            Some(commands::keyboard(
                std::io::stdin(),
                ranges,
                cfg.keyboard_step,
            ))
        }
    };
    if operator.is_some() {
        println!(
            "operator confirms each step: start (r, or gamepad button {}) to leave damping for the default pose, go (g, or button {}) for the policy; stop: space, gamepad {:?}, Ctrl-C",
            cfg.gamepad.start_button, cfg.gamepad.go_button, cfg.gamepad.stop_buttons
        );
    }
    let model = RobotModel::build(&task, &robot_cfg, &Terrain::new(&task.terrain))?;
    let mut robot: Box<dyn anybipe_deploy::Robot> = match args.robot.as_str() {
        "unitree" => {
            let joints: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
            let (ucfg, slots, modes) = anybipe_deploy::unitree::robot::UnitreeConfig::from_robot(
                &robot_cfg.path,
                robot_cfg.unitree.as_ref(),
                &joints,
            )?;
            Box::new(anybipe_deploy::unitree::robot::UnitreeRobot::open(
                &ucfg,
                slots,
                modes,
                args.domain,
                &args.interface,
                twin.accelerometer,
            )?)
        }
        "sim" => {
            let start = if args.sim_start_offset != 0.0 {
                StartPose::offset(&model, args.sim_start_offset)
            } else {
                StartPose::Default
            };
            Box::new(SimRobot::new(&task, &robot_cfg, &twin, &start)?)
        }
        other => bail!("--robot {other}: give `sim` or `unitree`"),
    };
    let opts = DeployOptions {
        duration_s: args.duration,
        commands,
        log: args.log.clone(),
        stop_file: args.stop_file.clone(),
        estimator_alpha: twin.estimator_alpha,
        policy: Some(approval.record.clone()),
        operator,
    };
    if let Some(parent) = args.log.parent() {
        std::fs::create_dir_all(parent)?;
    }
    anybipe_deploy::runtime::catch_interrupt();
    println!(
        "deploy {} on {} at {:.0} Hz for {:.1} s; log {}",
        args.policy.display(),
        robot.name(),
        1.0 / task.policy_dt(),
        args.duration,
        args.log.display()
    );
    let r = deploy(&task, &model, &policy, robot.as_mut(), &cfg, &opts)?;
    for tr in &r.transitions {
        match &tr.fault {
            Some(f) => println!(
                "[{:7.3} s] {} -> {}: {f}",
                tr.t,
                tr.from.name(),
                tr.to.name()
            ),
            None => println!("[{:7.3} s] {} -> {}", tr.t, tr.from.name(), tr.to.name()),
        }
    }
    println!(
        "{} steps at {:.1} ms: jitter median {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} deadline(s) missed; inference median {:.3} ms, max {:.3} ms; largest ramp step {:.4} rad",
        r.steps,
        r.period_s * 1e3,
        r.jitter.median * 1e3,
        r.jitter.p99 * 1e3,
        r.jitter.max * 1e3,
        r.missed_deadlines,
        r.inference.median * 1e3,
        r.inference.max * 1e3,
        r.largest_ramp_step
    );
    for (t, p) in &r.presses {
        println!("[{t:7.3} s] press: {p}");
    }
    match &r.fault {
        Some(f) => println!("stopped by the supervisor: {f}; log {}", r.log.display()),
        None => println!("ended as planned (damping); log {}", r.log.display()),
    }
    Ok(())
}
