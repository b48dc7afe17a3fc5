//! What the deployment tests and the jitter benchmark share: the shipped tasks loaded, a policy
//! whose output is NaN, the stand-in robot.
#![allow(dead_code)]
pub mod standin;

use anybipe_deploy::{Commands, DeployConfig, DeployOptions, DeployReport, Robot, deploy};
use anybipe_eval::TwinConfig;
use anybipe_policy::{ActorExport, OnnxActivation, OnnxPolicy, export_actor};
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use std::path::{Path, PathBuf};

/// The repository's root (the shipped tasks and robots).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A shipped task with its robot, model and twin settings.
pub struct Setup {
    pub task: TaskConfig,
    pub robot_cfg: RobotConfig,
    pub model: RobotModel,
    pub twin: TwinConfig,
}

/// Loads the shipped task at `task` (relative to the root).
pub fn setup(task: &str) -> Setup {
    let (task, robot_cfg) = TaskConfig::load(&root().join(task)).expect("the shipped task");
    let model = RobotModel::build(&task, &robot_cfg, &Terrain::new(&task.terrain)).unwrap();
    let twin = TwinConfig::from_task(&task.path, task.twin.as_ref()).unwrap();
    Setup {
        task,
        robot_cfg,
        model,
        twin,
    }
}

/// Deploys `policy` on `robot` for `seconds` under `cfg`, commanded by the task's twin schedule
/// (or `track` where it has none), logging to `log`; a file `STOP` beside the log is an operator
/// stop.
pub fn run(
    s: &Setup,
    policy: &OnnxPolicy,
    robot: &mut dyn Robot,
    cfg: &DeployConfig,
    seconds: f64,
    track: [f64; 3],
    log: PathBuf,
) -> DeployReport {
    let opts = DeployOptions {
        duration_s: seconds,
        commands: Commands::Schedule(s.twin.schedule_or(track)),
        stop_file: log.parent().map(|d| d.join("STOP")),
        log,
        estimator_alpha: s.twin.estimator_alpha,
        policy: None,
        operator: None,
    };
    deploy(&s.task, &s.model, policy, robot, cfg, &opts).expect("the deployment runs")
}

/// A policy of the task's layout whose normaliser divides by the smallest f32: gravity's z and
/// the forward command become -inf and +inf, and their sum NaN (the exporter refuses NaN
/// parameters, so a NaN must come from the inputs).
pub fn nan_policy(task: &TaskConfig, model: &RobotModel, dir: &Path) -> OnnxPolicy {
    let layout = anybipe_sim::ObsLayout::new(task, model);
    let (n_in, n) = (layout.policy.len(), model.joints.len());
    let mut params = vec![1.0f32; n_in * n];
    params.extend(vec![0.0f32; n]);
    let path = dir.join("nan.onnx");
    export_actor(
        &path,
        &ActorExport {
            sizes: &[n_in, n],
            activation: OnnxActivation::Elu,
            params: &params,
            obs_mean: &vec![0.0; n_in],
            obs_std: &vec![f32::from_bits(1); n_in],
            eps: 0.0,
            obs_clip: None,
            input_names_doc: &layout.policy,
        },
    )
    .unwrap();
    OnnxPolicy::load(&path).unwrap()
}
