//! The arguments of the stages the loop runs as child processes: `anybipe train`, `design` and
//! `eval`. The command line parses them (`#[command(flatten)]`-free: each is a subcommand's
//! `clap::Args`), the loop builds them as values and [`Stage::to_args`] turns them into the
//! command line; parsing that command line gives the same value back (tested per stage).
use crate::spec::{ReferenceSpec, RewardSpec};
use std::path::PathBuf;

/// Arguments of `anybipe train`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct TrainArgs {
    /// Task file (TOML); its [train] section holds the PPO hyperparameters (rsl_rl defaults).
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    pub task: PathBuf,
    /// Reward: `reference` for the robot's human-engineered reward (rewards/<robot>.rs), or a
    /// reward source file (*.rs, see `anybipe reward form`): it is validated, compiled into
    /// <out>/reward/, and loaded only after this process has entered the sandbox (writable: --out).
    #[arg(long, default_value = RewardSpec::REFERENCE)]
    pub reward: RewardSpec,
    /// Reference policy for the teacher term: onnx:<file>, checkpoint:<file>, sine or pd.
    #[arg(long)]
    pub reference: Option<ReferenceSpec>,
    /// Run folder (checkpoints model_<it>.ckpt, TensorBoard events, policy.onnx).
    #[arg(long, default_value = "runs/train")]
    pub out: PathBuf,
    /// Continue from the latest checkpoint in --out.
    #[arg(long)]
    pub resume: bool,
    /// Iterations (overrides [train] max_iterations).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Number of envs (overrides env.num_envs).
    #[arg(long)]
    pub envs: Option<usize>,
    /// Threads (overrides env.threads; 0: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of the env and the networks (overrides env.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Stop as soon as E_train per episode (rolling mean over 100 episodes) reaches this value,
    /// and print the wall time, iterations and env steps it took (the time-to-walk benchmark).
    #[arg(long, value_name = "E_TRAIN")]
    pub until_success: Option<f32>,
    /// Every --walk-check-every iterations, save a checkpoint and run its policy in the default
    /// sim-to-sim twin (`anybipe eval`, in a child process); stop at the first one that walks
    /// (no fall, at least 0.7 of the commanded forward speed) and print the training time,
    /// iterations and env steps to it, with its SA light. Only with `--reward reference`: a run
    /// that loads reward code is sandboxed and may not start the evaluation.
    #[arg(long)]
    pub until_walks: bool,
    /// Iterations between the walk checks of --until-walks (default 100).
    #[arg(long, value_name = "N")]
    pub walk_check_every: Option<usize>,
    /// CAPS smoothness of at least LAMBDA: raises `[train.algorithm.smoothness_cfg]`
    /// `temporal_coef` and `spatial_coef` to it (the loop sets it for a round whose evaluation
    /// failed SA's action-rate check; `docs/results/smoothness.md`).
    #[arg(long, value_name = "LAMBDA")]
    pub smoothness: Option<f32>,
    /// CPU seconds the sandboxed run may use with a compiled reward (default: no limit).
    #[arg(long)]
    pub cpu_limit: Option<u64>,
    /// Address space (GiB) the sandboxed run may use with a compiled reward.
    #[arg(long, default_value_t = 64)]
    pub memory_limit_gib: u64,
}

/// Iterations between the walk checks of `--until-walks` when `--walk-check-every` is not given.
pub const WALK_CHECK_EVERY: usize = 100;

impl TrainArgs {
    /// A training of `reward` into `out` with every other argument at its default.
    pub fn new(task: PathBuf, reward: RewardSpec, out: PathBuf) -> Self {
        Self {
            task,
            reward,
            reference: None,
            out,
            resume: false,
            iterations: None,
            envs: None,
            threads: None,
            seed: None,
            until_success: None,
            until_walks: false,
            walk_check_every: None,
            smoothness: None,
            cpu_limit: None,
            memory_limit_gib: 64,
        }
    }

    /// Whether the process will load candidate code (a reward file, not `reference`).
    pub fn loads_candidate_code(&self) -> bool {
        self.reward.loads_candidate_code()
    }
}

/// Arguments of `anybipe design`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct DesignArgs {
    /// Task file; its [llm] section configures the model (absent: the offline designer).
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    pub task: PathBuf,
    /// Round folder: compiled prompts, the LLM's requests and answers (replayed on a rerun),
    /// one folder per candidate, round.json.
    #[arg(long, default_value = "runs/design")]
    pub out: PathBuf,
    /// Model as <provider>:<model>, provider `openai` (any OpenAI-compatible server) or `anthropic`;
    /// `offline` forces the offline designer. Overrides the task's [llm].
    #[arg(long)]
    pub llm: Option<String>,
    /// Base URL of the server (overrides [llm] base_url).
    #[arg(long)]
    pub base_url: Option<String>,
    /// Candidates (overrides [llm] k).
    #[arg(long)]
    pub k: Option<usize>,
    /// Sampling temperature (overrides [llm] temperature; the paper's 0.4).
    #[arg(long)]
    pub temperature: Option<f64>,
    /// Most tokens per answer (overrides [llm] max_tokens).
    #[arg(long)]
    pub max_tokens: Option<u32>,
    /// Seconds per request before it is retried (overrides [llm] timeout_s).
    #[arg(long)]
    pub timeout: Option<f64>,
    /// Repair requests per failed candidate.
    #[arg(long, default_value_t = 1)]
    pub repairs: usize,
    /// A later iteration: the previous round's folder (its round.json and candidates). Needs
    /// --trained and --best; the feedback prompt is compiled from them.
    #[arg(long, requires_all = ["trained", "best"])]
    pub previous: Option<PathBuf>,
    /// The `anybipe train` run folder of the best candidate (reward_reflection.json, selection.json).
    #[arg(long, requires = "previous")]
    pub trained: Option<PathBuf>,
    /// Name of the best candidate of the previous round (its folder name).
    #[arg(long, requires = "previous")]
    pub best: Option<String>,
    /// The first iteration after the loop trained the robot's reference reward R_ref: that
    /// training's run folder. The feedback prompt is compiled from it (with --evaluation, from its
    /// policy's evaluation too), R_ref's code standing as the best so far.
    #[arg(long, conflicts_with = "previous")]
    pub reference_run: Option<PathBuf>,
    /// The `anybipe eval` folder of the best candidate's policy (or of R_ref's, with
    /// --reference-run): its feedback.md (twin and reality per-term gaps, unmeasurable terms,
    /// failed safety checks) goes into the feedback prompt.
    #[arg(long)]
    pub evaluation: Option<PathBuf>,
    /// The previous iteration's training failures (`anybipe run` writes `training_failures.json`:
    /// `[{"name", "cause"}]` for trainings that crashed, timed out or diverged); they go into the
    /// feedback prompt with the candidates that failed before training.
    #[arg(long, requires = "previous")]
    pub training_failures: Option<PathBuf>,
    /// A reward of your own (a reward source file, *.rs) to start from instead of the robot's
    /// reference reward: the first round's template for the offline designer, and the coding
    /// reference an LLM is shown in every round. Not with --reference-run (R_ref's code is
    /// then the best so far).
    #[arg(long, conflicts_with = "reference_run")]
    pub template: Option<PathBuf>,
    /// Seed of the offline designer.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl DesignArgs {
    /// A first round on `task` into `out` with every other argument at its default.
    pub fn new(task: PathBuf, out: PathBuf) -> Self {
        Self {
            task,
            out,
            llm: None,
            base_url: None,
            k: None,
            temperature: None,
            max_tokens: None,
            timeout: None,
            repairs: 1,
            previous: None,
            trained: None,
            best: None,
            reference_run: None,
            evaluation: None,
            training_failures: None,
            template: None,
            seed: 1,
        }
    }
}

/// Arguments of `anybipe eval`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct EvalArgs {
    /// The policy (ONNX, as `anybipe train` exports it) to run in the twin. Optional with --log:
    /// then only the logs are evaluated.
    pub policy: Option<PathBuf>,
    /// Task file: its [twin], [mapping] and [safety] sections configure the evaluation.
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    pub task: PathBuf,
    /// Reward whose terms are re-measured: `reference` (the robot's human-engineered reward) or a
    /// reward source file (*.rs), compiled and loaded inside the sandbox as for training.
    #[arg(long, default_value = RewardSpec::REFERENCE)]
    pub reward: RewardSpec,
    /// A real robot's state-tracker log (MCAP, docs/state-tracker-log.md); may be repeated.
    #[arg(long = "log")]
    pub logs: Vec<PathBuf>,
    /// The training run folder, for the training column (its reward_reflection.json); default:
    /// the policy's folder when it has one.
    #[arg(long)]
    pub training: Option<PathBuf>,
    /// Terrain scenarios of the twin, comma-separated (`flat`, a tile type, `all`); overrides
    /// [twin] terrains.
    #[arg(long)]
    pub terrains: Option<String>,
    /// Evaluation folder (twin logs twin_<terrain>.mcap, evaluation.json, table2.md, feedback.md).
    #[arg(long, default_value = "runs/eval")]
    pub out: PathBuf,
    /// Instead of one evaluation: the twin once matched to training, once per difference of
    /// [twin] switched on alone, and once with all, to see which difference breaks the policy
    /// (flat ground; writes sweep.md and sweep.json).
    #[arg(long, requires = "policy", conflicts_with = "logs")]
    pub sweep: bool,
    /// Replace an evaluation already in --out (otherwise it is kept and the command refuses).
    #[arg(long)]
    pub overwrite: bool,
    /// Also render the flat-ground twin run to a video (twin_flat.webm, first 10 s, with its
    /// record twin_flat.json); needs ffmpeg and an offscreen OpenGL (scripts/setup-video.sh).
    #[arg(long, conflicts_with = "sweep")]
    pub video: bool,
}

impl EvalArgs {
    /// An evaluation of `policy` into `out` with every other argument at its default.
    pub fn new(policy: Option<PathBuf>, task: PathBuf, reward: RewardSpec, out: PathBuf) -> Self {
        Self {
            policy,
            task,
            reward,
            logs: Vec::new(),
            training: None,
            terrains: None,
            out,
            sweep: false,
            overwrite: false,
            video: false,
        }
    }

    /// Whether the process will load candidate code (a reward file, not `reference`).
    pub fn loads_candidate_code(&self) -> bool {
        self.reward.loads_candidate_code()
    }
}

/// Arguments of `anybipe render`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RenderArgs {
    /// The state-tracker log (MCAP) to replay: a twin run, a deployment, a real robot's log.
    pub log: PathBuf,
    /// The task the log belongs to (its robot, and for a twin log the twin's world).
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    pub task: PathBuf,
    /// The video (WebM); default: the log's path with `.webm`. Its record goes beside it (`.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Frame width and height (pixels, even).
    #[arg(long, default_value_t = 480)]
    pub width: u32,
    #[arg(long, default_value_t = 360)]
    pub height: u32,
    /// Frames per second.
    #[arg(long, default_value_t = 25.0)]
    pub fps: f64,
    /// Where in the log the video starts (s).
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// Longest length of the video (s of the log).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
}

impl RenderArgs {
    /// A render of `log` into `out` with every other argument at its default.
    pub fn new(log: PathBuf, task: PathBuf, out: Option<PathBuf>) -> Self {
        Self {
            log,
            task,
            out,
            width: 480,
            height: 360,
            fps: 25.0,
            start: 0.0,
            seconds: 10.0,
        }
    }

    /// The video file: `--out`, or the log's path with `.webm`.
    pub fn video(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| self.log.with_extension("webm"))
    }
}

/// A stage job of the loop: the subcommand and its arguments.
#[derive(clap::Subcommand, Debug, Clone, PartialEq)]
pub enum Stage {
    /// `anybipe train`.
    Train(TrainArgs),
    /// `anybipe design`.
    Design(DesignArgs),
    /// `anybipe eval`.
    Eval(EvalArgs),
    /// `anybipe render`.
    Render(RenderArgs),
}

/// Builds a command line flag by flag.
struct Line(Vec<String>);

impl Line {
    fn flag(&mut self, name: &str) {
        self.0.push(format!("--{name}"));
    }

    /// `--name=value`: one word, so a value that starts with `-` stays a value.
    fn value(&mut self, name: &str, v: impl ToString) {
        self.0.push(format!("--{name}={}", v.to_string()));
    }

    fn path(&mut self, name: &str, p: &std::path::Path) {
        self.value(name, p.display());
    }

    fn some(&mut self, name: &str, v: Option<impl ToString>) {
        if let Some(v) = v {
            self.value(name, v);
        }
    }

    fn some_path(&mut self, name: &str, p: Option<&PathBuf>) {
        if let Some(p) = p {
            self.path(name, p);
        }
    }

    fn switch(&mut self, name: &str, on: bool) {
        if on {
            self.flag(name);
        }
    }
}

impl Stage {
    /// The subcommand's name.
    pub fn name(&self) -> &'static str {
        match self {
            Stage::Train(_) => "train",
            Stage::Design(_) => "design",
            Stage::Eval(_) => "eval",
            Stage::Render(_) => "render",
        }
    }

    /// The command line (after the program's name) that parses back to `self`. Every argument
    /// is written, defaults included, so a job's log shows all it was told. Paths go through
    /// `display()`: the loop's folders must be valid UTF-8.
    pub fn to_args(&self) -> Vec<String> {
        let mut l = Line(vec![self.name().to_string()]);
        match self {
            Stage::Train(a) => {
                l.path("task", &a.task);
                l.value("reward", &a.reward);
                l.some("reference", a.reference.as_ref());
                l.path("out", &a.out);
                l.switch("resume", a.resume);
                l.some("iterations", a.iterations);
                l.some("envs", a.envs);
                l.some("threads", a.threads);
                l.some("seed", a.seed);
                l.some("until-success", a.until_success);
                l.switch("until-walks", a.until_walks);
                l.some("walk-check-every", a.walk_check_every);
                l.some("smoothness", a.smoothness);
                l.some("cpu-limit", a.cpu_limit);
                l.value("memory-limit-gib", a.memory_limit_gib);
            }
            Stage::Design(a) => {
                l.path("task", &a.task);
                l.path("out", &a.out);
                l.some("llm", a.llm.as_ref());
                l.some("base-url", a.base_url.as_ref());
                l.some("k", a.k);
                l.some("temperature", a.temperature);
                l.some("max-tokens", a.max_tokens);
                l.some("timeout", a.timeout);
                l.value("repairs", a.repairs);
                l.some_path("previous", a.previous.as_ref());
                l.some_path("trained", a.trained.as_ref());
                l.some("best", a.best.as_ref());
                l.some_path("reference-run", a.reference_run.as_ref());
                l.some_path("evaluation", a.evaluation.as_ref());
                l.some_path("training-failures", a.training_failures.as_ref());
                l.some_path("template", a.template.as_ref());
                l.value("seed", a.seed);
            }
            Stage::Eval(a) => {
                l.path("task", &a.task);
                l.value("reward", &a.reward);
                for log in &a.logs {
                    l.path("log", log);
                }
                l.some_path("training", a.training.as_ref());
                l.some("terrains", a.terrains.as_ref());
                l.path("out", &a.out);
                l.switch("sweep", a.sweep);
                l.switch("overwrite", a.overwrite);
                l.switch("video", a.video);
                // The positional last, after `--`: a path is never taken for a flag.
                if let Some(p) = &a.policy {
                    l.0.push("--".into());
                    l.0.push(p.display().to_string());
                }
            }
            Stage::Render(a) => {
                l.path("task", &a.task);
                l.some_path("out", a.out.as_ref());
                l.value("width", a.width);
                l.value("height", a.height);
                l.value("fps", a.fps);
                l.value("start", a.start);
                l.value("seconds", a.seconds);
                l.0.push("--".into());
                l.0.push(a.log.display().to_string());
            }
        }
        l.0
    }
}
