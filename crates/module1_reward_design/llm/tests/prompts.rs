//! The compiled prompts, as the model receives them: the feedback stage is compared with a
//! checked-in snapshot (regenerate with `UPDATE_SNAPSHOTS=1 cargo test -p anybipe-llm --test prompts`
//! and review the diff); templates can be overridden per task.
use anybipe_llm::prompts::{
    self, CodingReference, FailedCandidate, FeedbackContext, TaskContext, Templates,
};
use anybipe_llm::{ConversationShape, Message, Role};
use anybipe_rewards::reflection::{Reflection, Sample};
use std::path::Path;

fn feedback_context() -> FeedbackContext {
    let mut reflection = Reflection::new(
        vec!["tracking_lin_vel".into(), "torques".into()],
        vec!["gt_survival".into(), "gt_success".into()],
    );
    for (it, track, torque, surv, succ) in [
        (100, 0.2, -0.5, 0.3, 0.02),
        (200, 0.6, -0.4, 0.8, 0.2),
        (300, 0.7, -0.4, 0.95, 0.41),
    ] {
        reflection.samples.push(Sample {
            iteration: it,
            terms: vec![track, torque],
            monitor: vec![surv, succ],
            terrain_level: 0.0,
            episode_length_s: 15.0,
        });
    }
    FeedbackContext {
        best_code: "use anybipe_state::State;\npub fn tracking_lin_vel(s: &State) -> f32 { 1.0 }\npub fn torques(s: &State) -> f32 { -1e-5 }\n".into(),
        best_score: 0.41,
        reflection,
        e_train: 0.41,
        evaluation: None,
        failures: vec![FailedCandidate {
            name: "candidate_3".into(),
            category: "compile".into(),
            feedback: "error[E0609] at line 2, column 5: no field `base_vel` on type `&State`\n  help: a field with a similar name exists: `base_lin_vel` (line 2)".into(),
            code: "use anybipe_state::State;\npub fn a(s: &State) -> f32 { s.base_vel[0] }".into(),
        }],
    }
}

#[test]
fn the_feedback_prompt_matches_its_snapshot() {
    let text = prompts::feedback_prompt(&Templates::builtin(), &feedback_context()).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/feedback_prompt.md");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, &text).unwrap();
    }
    let want =
        std::fs::read_to_string(&path).expect("snapshot exists (UPDATE_SNAPSHOTS=1 writes it)");
    assert_eq!(
        text, want,
        "the feedback prompt changed; review and regenerate the snapshot"
    );
}

#[test]
fn the_feedback_prompt_says_which_sa_check_failed_by_how_much_and_the_terms_that_answer_it() {
    let mut f = feedback_context();
    f.evaluation = Some(
        "Safety check SA (base level: ...; warning level: ...):
- twin:flat: RED
  - dof_limits (base level): `abad_L_joint` 0.067 rad past its limit in 3.1 % of steps (allowed 0.0 %)
  - action_rate (warning level): joint targets moving at up to 14.2 rad/s in 61 % of steps
- twin:rough: RED
  - dof_limits (base level): `knee_R_joint` 0.10 rad past its limit in 1.0 % of steps
"
        .into(),
    );
    let text = prompts::feedback_prompt(&Templates::builtin(), &f).unwrap();
    let section = text
        .split("## What SA asks of the reward\n")
        .nth(1)
        .unwrap_or_else(|| panic!("no SA section:\n{text}"));
    let lines: Vec<&str> = section.lines().filter(|l| l.starts_with("- `")).collect();
    // One line per check (the first world's figure), in SA's order.
    assert_eq!(lines.len(), 2, "{section}");
    assert!(lines[0].starts_with(
        "- `dof_limits` (base level) failed: `abad_L_joint` 0.067 rad past its limit in 3.1 %"
    ));
    assert!(lines[0].contains("`dof_pos_limits`"), "{}", lines[0]);
    assert!(lines[1].contains("14.2 rad/s in 61 %") && lines[1].contains("`action_rate`"));
    assert!(lines[1].contains("CAPS smoothness"), "{}", lines[1]);
    // Without an evaluation, or with every check passed, there is no such section.
    f.evaluation = Some("- twin:flat: GREEN (all checks passed)\n".into());
    let text = prompts::feedback_prompt(&Templates::builtin(), &f).unwrap();
    assert!(!text.contains("What SA asks"), "{text}");
}

#[test]
fn the_task_prompt_and_a_conversation_in_eureka_shape() {
    let t = Templates::builtin();
    let task = prompts::task_prompt(
        &t,
        &TaskContext {
            task_description: "Walk on flat ground following velocity commands.".into(),
            robot_description: "A 6-DoF point-foot biped.".into(),
            joint_names: vec!["abad_L".into(), "hip_L".into()],
            feet: vec!["foot_L".into(), "foot_R".into()],
            base_height_target: 0.62,
            mass: 17.8,
            air_time: 0.4,
            policy_dt: 0.02,
            episode_length_s: 20.0,
            selection: vec![("terrain_level".into(), 0.1)],
        },
    )
    .unwrap();
    assert!(
        task.contains("base-height target: 0.620 m") && task.contains("0.1 x terrain_level"),
        "{task}"
    );
    let system = prompts::system_prompt(
        &t,
        anybipe_candidates::GUIDE,
        &CodingReference::OwnRobot("pub fn x() {}".into()),
    )
    .unwrap();
    assert!(
        system.contains("pub fn x() {}") && system.contains("Term names must not start with `gt_`")
    );
    let feedback = prompts::feedback_prompt(&t, &feedback_context()).unwrap();
    let conv = prompts::conversation(
        ConversationShape::Eureka,
        system.clone(),
        task.clone(),
        Some(("best answer".into(), feedback.clone())),
    );
    let roles: Vec<Role> = conv.iter().map(|m: &Message| m.role).collect();
    assert_eq!(
        roles,
        [Role::System, Role::User, Role::Assistant, Role::User]
    );
    let single = prompts::conversation(
        ConversationShape::Single,
        system,
        task.clone(),
        Some(("best answer".into(), feedback.clone())),
    );
    assert_eq!(single.len(), 2);
    assert!(
        single[1].content.starts_with(task.trim_end()) && single[1].content.ends_with(&feedback)
    );
}

#[test]
fn a_task_folder_overrides_one_template_and_bad_placeholders_are_named() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("prompt-override");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("feedback.md"), "Score {{best_score}}; {{e_train}}").unwrap();
    let t = Templates::load(Some(&dir)).unwrap();
    assert_eq!(
        prompts::feedback_prompt(&t, &feedback_context()).unwrap(),
        "Score 0.4100; 0.410"
    );
    std::fs::write(dir.join("feedback.md"), "{{best_scroe}}").unwrap();
    let e = prompts::feedback_prompt(&Templates::load(Some(&dir)).unwrap(), &feedback_context())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("feedback.md") && e.contains("{{best_scroe}}"),
        "{e}"
    );
}
