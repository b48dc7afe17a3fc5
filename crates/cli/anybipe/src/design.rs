//! `anybipe design`: one round of Module 1 on a task: the prompts compiled from the task, K reward
//! candidates from an LLM (or the offline designer when none is configured), their code extracted,
//! validated, compiled and smoke-checked, failed LLM candidates repaired once.
use anybipe_llm::designer::Designer;
use anybipe_llm::prompts::{
    self, CodingReference, FailedCandidate, FeedbackContext, TaskContext, Templates,
};
use anybipe_llm::round::{Source, run_round};
use anybipe_llm::{LlmClient, LlmConfig, ProviderKind};
use anybipe_rewards::reflection::Reflection;
use anybipe_runfiles::round::{
    CANDIDATES_DIR, LLM_DIR, ROUND_FILE, RoundReport, SOURCE_FILE, SteeringReport,
};
use anybipe_sim::{LocomotionEnv, TaskConfig};
use anybipe_stages::DesignArgs;
use anyhow::{Context, Result, bail};
use std::path::Path;

fn task_context(task: &TaskConfig, env: &LocomotionEnv) -> TaskContext {
    let robot = env.robot();
    let mass = env.variants().first().map_or(0.0, |v| v.total_mass);
    let desc = if robot.robot.description.is_empty() {
        robot.robot.name.clone()
    } else {
        robot.robot.description.clone()
    };
    TaskContext {
        task_description: task.description.clone(),
        robot_description: desc,
        joint_names: robot.joints.iter().map(|j| j.name.clone()).collect(),
        feet: robot.robot.feet.clone(),
        base_height_target: robot.robot.nominal_base_height,
        mass,
        air_time: if task.observations.gait_clock {
            task.observations.gait_period / 2.0
        } else {
            0.4
        },
        policy_dt: task.policy_dt(),
        episode_length_s: task.env.episode_length_s,
        selection: Vec::new(),
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not the expected JSON", path.display()))
}

/// The feedback of a later iteration and the best candidate's code.
fn feedback_context(
    previous: &Path,
    round: &RoundReport,
    trained: &Path,
    best: &str,
    evaluation: Option<&Path>,
    training_failures: Option<&Path>,
) -> Result<FeedbackContext> {
    let best_report = round
        .candidates
        .iter()
        .find(|c| c.name == best)
        .with_context(|| {
            format!(
                "--best {best}: no such candidate in {}",
                previous.join(ROUND_FILE).display()
            )
        })?;
    let best_code = std::fs::read_to_string(best_report.dir.join(SOURCE_FILE))
        .with_context(|| format!("reading the source of --best {best}"))?;
    let code_of = |dir: &Path| {
        std::fs::read_to_string(dir.join(SOURCE_FILE)).unwrap_or_else(|_| "(no code)".into())
    };
    let mut failures: Vec<FailedCandidate> = round
        .candidates
        .iter()
        .filter(|c| !c.category.is_runnable())
        .map(|c| FailedCandidate {
            name: c.name.clone(),
            category: c.category.label().to_string(),
            feedback: c.feedback.clone(),
            code: code_of(&c.dir),
        })
        .collect();
    if let Some(file) = training_failures {
        let list: Vec<anybipe_runfiles::TrainingFailure> = read_json(file)?;
        for f in list {
            let name = f.name;
            let Some(c) = round.candidates.iter().find(|c| c.name == name) else {
                bail!(
                    "--training-failures {}: no candidate `{name}` in {}",
                    file.display(),
                    previous.join(ROUND_FILE).display()
                );
            };
            failures.push(FailedCandidate {
                name,
                category: "training".into(),
                feedback: format!(
                    "It compiled and passed the smoke check, but its training ended early: {}",
                    f.cause
                ),
                code: code_of(&c.dir),
            });
        }
    }
    trained_feedback(best_code, trained, evaluation, failures)
}

/// The feedback on one trained reward `best_code`: its training run's reflection and selection,
/// and its evaluation's feedback when there is one.
fn trained_feedback(
    best_code: String,
    trained: &Path,
    evaluation: Option<&Path>,
    failures: Vec<FailedCandidate>,
) -> Result<FeedbackContext> {
    let reflection: Reflection = read_json(&trained.join(anybipe_runfiles::REFLECTION_FILE))?;
    let selection: anybipe_runfiles::Selection =
        read_json(&trained.join(anybipe_runfiles::SELECTION_FILE))?;
    Ok(FeedbackContext {
        best_code,
        best_score: selection.score,
        reflection,
        e_train: selection.e_train,
        evaluation: match evaluation {
            Some(dir) => {
                let file = dir.join(anybipe_runfiles::evaluation::FEEDBACK_FILE);
                Some(std::fs::read_to_string(&file).with_context(|| {
                    format!(
                        "--evaluation: reading {} (written by `anybipe eval`)",
                        file.display()
                    )
                })?)
            }
            None => None,
        },
        failures,
    })
}

/// The robot's reference reward R_ref (its own or the generic one for its feet), where the
/// offline designer and `--reference-run` start from.
fn reference_source(robot: &anybipe_sim::RobotConfig) -> Result<&'static str> {
    Ok(crate::loading::reference_reward(robot)?.1)
}

/// Runs `anybipe design`.
pub fn run(args: DesignArgs) -> Result<()> {
    if args.evaluation.is_some() && args.previous.is_none() && args.reference_run.is_none() {
        bail!("--evaluation needs --previous (a later iteration) or --reference-run (R_ref's)");
    }
    let path = crate::simulate::resolve(&args.task);
    let (mut task, robot) = TaskConfig::load(&path)?;
    let mut cfg = LlmConfig::from_task(&path, task.llm.as_ref())?;
    let mut use_llm = task.llm.is_some();
    if let Some(spec) = &args.llm {
        if spec == "offline" {
            use_llm = false;
        } else {
            let (provider, model) = spec.split_once(':').with_context(|| {
                format!("--llm {spec}: give <provider>:<model>, e.g. openai:gpt-4o")
            })?;
            cfg.provider = match provider {
                "openai" => ProviderKind::Openai,
                "anthropic" => ProviderKind::Anthropic,
                other => bail!("--llm {spec}: unknown provider `{other}` (openai or anthropic)"),
            };
            cfg.model = model.to_string();
            use_llm = true;
        }
    }
    if let Some(url) = &args.base_url {
        cfg.base_url = url.clone();
    }
    if let Some(t) = args.temperature {
        cfg.temperature = t;
    }
    if let Some(m) = args.max_tokens {
        cfg.max_tokens = m;
    }
    if let Some(t) = args.timeout {
        cfg.timeout_s = t;
    }
    let k = args.k.unwrap_or(cfg.k);
    task.env.num_envs = 1;
    task.env.threads = 1;
    let env = LocomotionEnv::new(task.clone(), robot.clone())?;
    let task_dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let templates = Templates::load(cfg.prompts.as_ref().map(|p| task_dir.join(p)).as_deref())?;
    // The user's own reward, when given, stands where the robot's reference reward would: the
    // coding reference and the first round's template.
    let template_source = match &args.template {
        Some(file) => {
            let src = std::fs::read_to_string(file)
                .with_context(|| format!("--template: reading {}", file.display()))?;
            // The checks every candidate passes, so that a bad template is named here rather
            // than in K rejected candidates.
            anybipe_candidates::validate::validate(&src, &anybipe_rewards::monitor::is_reserved)
                .map_err(|e| {
                    anyhow::anyhow!(
                        "--template {}: not a reward in the candidate form:\n{}",
                        file.display(),
                        e.feedback()
                    )
                })?;
            src
        }
        None => reference_source(&robot)?.to_string(),
    };
    let reference = CodingReference::OwnRobot(template_source.clone());
    let system = prompts::system_prompt(&templates, anybipe_candidates::GUIDE, &reference)?;
    let task_text = prompts::task_prompt(&templates, &task_context(&task, &env))?;
    let prompt_dir = args.out.join("prompts");
    std::fs::create_dir_all(&prompt_dir)
        .with_context(|| format!("creating {}", prompt_dir.display()))?;
    anybipe_runfiles::write_atomic(&prompt_dir.join("system.md"), system.as_bytes())?;
    anybipe_runfiles::write_atomic(&prompt_dir.join("task.md"), task_text.as_bytes())?;
    // The previous round (a later iteration): its candidates for the feedback, its smoothness
    // answer to keep.
    let previous_round: Option<RoundReport> = match &args.previous {
        Some(p) => Some(read_json(&p.join(ROUND_FILE))?),
        None => None,
    };
    let feedback = match (
        &args.previous,
        &previous_round,
        &args.trained,
        &args.best,
        &args.reference_run,
    ) {
        (Some(p), Some(round), Some(t), Some(b), _) => Some(feedback_context(
            p,
            round,
            t,
            b,
            args.evaluation.as_deref(),
            args.training_failures.as_deref(),
        )?),
        (None, _, _, _, Some(r)) => Some(trained_feedback(
            reference_source(&robot)?.to_string(),
            r,
            args.evaluation.as_deref(),
            Vec::new(),
        )?),
        _ => None,
    };
    let last = match &feedback {
        Some(f) => {
            let text = prompts::feedback_prompt(&templates, f)?;
            anybipe_runfiles::write_atomic(&prompt_dir.join("feedback.md"), text.as_bytes())?;
            println!(
                "feedback prompt compiled from {} (written to {})",
                args.trained
                    .as_ref()
                    .or(args.reference_run.as_ref())
                    .map_or(String::new(), |t| t.display().to_string()),
                prompt_dir.join("feedback.md").display()
            );
            Some((format!("```rust\n{}\n```", f.best_code.trim_end()), text))
        }
        None => None,
    };
    let messages = prompts::conversation(cfg.conversation, system, task_text, last);
    // What the evaluation asks of the training itself, whoever writes the rewards: CAPS
    // smoothness when SA's action-rate check failed, kept from the previous round once asked.
    let steering = feedback
        .as_ref()
        .and_then(|f| f.evaluation.as_deref())
        .map(anybipe_llm::designer::Steering::from_feedback);
    let smoothness = anybipe_llm::designer::smoothness_answer(
        steering.as_ref(),
        previous_round.as_ref().and_then(|r| r.smoothness.as_ref()),
    );
    let mut opts = anybipe_candidates::BatchOptions::new(
        &args.out.join(CANDIDATES_DIR),
        &path,
        crate::reward::worker_command()?,
    );
    opts.cpu_seconds = 20;
    let client;
    let mut designer;
    // The offline designer's changes in answer to the evaluation (an LLM's are in its code).
    let mut offline_answers: Vec<String> = Vec::new();
    let source = if use_llm {
        client = LlmClient::new(
            cfg,
            path.parent().unwrap_or(Path::new(".")),
            &args.out.join(LLM_DIR),
        )?;
        println!(
            "asking {} at {} for {k} candidates",
            client.config().model,
            client.config().base_url()
        );
        Source::Llm(&client)
    } else {
        println!(
            "no LLM configured: the offline designer proposes {k} candidates (no LLM is used)"
        );
        // Its library: the catalog and the coding reference the LLM is shown (another robot's
        // terms index joints this robot may not have: the smoke check would reject them).
        let refs: Vec<(&str, &str)> = match &reference {
            CodingReference::OwnRobot(src) => vec![(robot.name.as_str(), src.as_str())],
            CodingReference::OtherRobot(name, src) => vec![(name.as_str(), src.as_str())],
            CodingReference::None => Vec::new(),
        };
        designer = Designer::new(args.seed, &refs);
        // Later iterations mutate the best candidate so far, guided by its reflection and by
        // what its evaluation said (SA's failed checks, the twin's tracking), as an LLM reads
        // them in the feedback prompt; the first starts from the robot's reference reward.
        let (template, guidance) = match &feedback {
            Some(f) => (f.best_code.clone(), Some(f.reflection.clone())),
            None => (template_source.clone(), None),
        };
        if let Some(st) = &steering {
            println!(
                "offline designer: steering from the evaluation: failed SA checks [{}], forward tracking {}",
                st.failed_checks.join(", "),
                st.forward_tracking
                    .map_or("not measured".into(), |r| format!("{:.0} %", 100.0 * r))
            );
            offline_answers = designer
                .steering_notes(&template, st)
                .map_err(|e| anyhow::anyhow!("offline designer: {e}"))?;
        }
        Source::Offline {
            designer: &mut designer,
            template,
            guidance,
            steering: steering.clone(),
        }
    };
    let mut report = run_round(source, &messages, k, args.repairs, &opts)?;
    if let Some(a) = &smoothness {
        println!("training: CAPS smoothness {} ({})", a.coef, a.reason);
    }
    report.steering = steering.as_ref().map(|st| SteeringReport {
        failed_checks: st.failed_checks.clone(),
        forward_tracking: st.forward_tracking,
        answers: if use_llm {
            st.failed_checks
                .iter()
                .map(|c| {
                    format!("SA's {c} check failed: in the feedback prompt, for the LLM to answer")
                })
                .collect()
        } else {
            offline_answers.clone()
        },
    });
    report.smoothness = smoothness;
    for c in &report.candidates {
        let first = c.headline();
        println!(
            "{:<14} {:<15} {:>3} terms  {}",
            c.name,
            c.category.label(),
            c.terms.len(),
            first.chars().take(90).collect::<String>()
        );
    }
    let (before, after) = report.success_rates();
    println!(
        "{}: SR {:.2} before repair, {:.2} after ({} repair requests); {} of {k} runnable",
        report.source, before, after, report.repairs, report.runnable_after
    );
    if let Some(l) = &report.ledger {
        println!("LLM: {l}");
    }
    for e in &report.errors {
        println!("request failed: {e}");
    }
    let json = serde_json::to_vec_pretty(&report)?;
    anybipe_runfiles::write_atomic(&args.out.join(ROUND_FILE), &json)?;
    Ok(())
}
