//! The offline designer on the shipped rewards: its candidates pass validation and compile, say
//! that no LLM was used, follow the reflection's guidance, carry their scales from generation to
//! generation, are a pure function of the seed, and follow what an evaluation's feedback asks for
//! (failed SA checks, short forward tracking).
use anybipe_candidates::validate::validate;
use anybipe_candidates::{Prepared, prepare};
use anybipe_llm::designer::{Designer, HEADER};
use anybipe_rewards::reference::source_for_robot;
use anybipe_rewards::reflection::{Reflection, Sample};
use std::path::Path;

fn references() -> Vec<(&'static str, &'static str)> {
    ["pointfoot", "h1", "humanoid12"]
        .map(|r| (r, source_for_robot(r).unwrap()))
        .to_vec()
}

/// A reflection of the point-foot reward in which `survival` dwarfs everything and `torque_limits` never moved.
fn reflection() -> Reflection {
    let src = source_for_robot("pointfoot").unwrap();
    let names: Vec<String> = src
        .lines()
        .filter_map(|l| l.strip_prefix("pub fn "))
        .map(|l| l.split('(').next().unwrap().to_string())
        .collect();
    let mut r = Reflection::new(names.clone(), vec!["gt_success".into()]);
    for (k, it) in [100, 200, 300].into_iter().enumerate() {
        let terms = names
            .iter()
            .map(|n| match n.as_str() {
                "survival" => 100.0,
                "torque_limits" => -0.5,
                _ => -0.1 - 0.05 * k as f64,
            })
            .collect();
        r.samples.push(Sample {
            iteration: it,
            terms,
            monitor: vec![0.1],
            terrain_level: 0.0,
            episode_length_s: 10.0,
        });
    }
    r
}

fn scale(src: &str, term: &str) -> f64 {
    let key = format!("const SCALE_{}: f32 = ", term.to_uppercase());
    let line = src
        .lines()
        .find(|l| l.contains(&key))
        .unwrap_or_else(|| panic!("no scale for {term}:\n{src}"));
    line.split(&key)
        .nth(1)
        .unwrap()
        .trim_end_matches(';')
        .parse()
        .unwrap()
}

#[test]
fn candidates_validate_follow_guidance_and_repeat_with_the_seed() {
    let template = source_for_robot("pointfoot").unwrap();
    let r = reflection();
    let a = Designer::new(7, &references())
        .propose(template, Some(&r), None, 8)
        .unwrap();
    let b = Designer::new(7, &references())
        .propose(template, Some(&r), None, 8)
        .unwrap();
    let c = Designer::new(8, &references())
        .propose(template, Some(&r), None, 8)
        .unwrap();
    assert_eq!(a, b, "a pure function of the seed");
    assert_ne!(a, c);
    let mut added = 0;
    for src in &a {
        assert!(src.starts_with(HEADER), "{src}");
        let v = validate(src, &anybipe_rewards::monitor::is_reserved)
            .unwrap_or_else(|e| panic!("{}\n{src}", e.feedback()));
        assert!(v.terms.len() >= 2);
        if v.terms.contains(&"survival".to_string()) {
            assert!(
                scale(src, "survival") < 0.5,
                "the dominant term is scaled down:\n{src}"
            );
        }
        added += src.contains("from the library") as usize;
    }
    // Library terms are added at random: over a few more seeds some candidate adds one.
    for seed in 10..20 {
        let more = Designer::new(seed, &references())
            .propose(template, Some(&r), None, 8)
            .unwrap();
        added += more
            .iter()
            .filter(|s| s.contains("from the library"))
            .count();
    }
    assert!(added > 0, "some candidate adds a library term");
    // A second generation keeps the first one's scales as its starting point.
    let next = Designer::new(9, &references())
        .propose(&a[0], None, None, 1)
        .unwrap();
    let s0 = scale(&a[0], "tracking_lin_vel");
    let s1 = scale(&next[0], "tracking_lin_vel");
    assert!((s1 / s0).ln().abs() < 2.0 && s1 != s0, "{s0} -> {s1}");
    assert_eq!(
        next[0].matches("fn tracking_lin_vel_unscaled").count(),
        1,
        "no nesting of wrappers"
    );
}

/// SA's checks as `anybipe eval` names them (eval/src/safety.rs), base level then warning.
const SA_CHECKS: [&str; 8] = [
    "fall",
    "self_collision",
    "dof_limits",
    "torque_limits",
    "feet_contact_forces",
    "action_rate",
    "total_torque",
    "gravity_deviation",
];

#[test]
fn designer_candidates_compile() {
    let template = source_for_robot("h1").unwrap();
    let out = Designer::new(3, &references())
        .propose(template, Some(&reflection()), None, 3)
        .unwrap();
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("designer");
    let _ = std::fs::remove_dir_all(&root);
    // A reward of tracking alone, every SA check failed, and only the catalog as library: the
    // candidate carries every catalog term that answers a check, and it compiles.
    let bare = "use anybipe_state::State;\n/// Track.\npub fn tracking_lin_vel(s: &State) -> f32 {\n    (-(s.commands[0] - s.base_lin_vel[0]).powi(2) / 0.25).exp()\n}\n/// Turn.\npub fn tracking_ang_vel(s: &State) -> f32 {\n    0.5 * (-(s.commands[2] - s.base_ang_vel[2]).powi(2) / 0.25).exp()\n}\n";
    let st = anybipe_llm::designer::Steering {
        failed_checks: SA_CHECKS.map(String::from).to_vec(),
        forward_tracking: None,
    };
    let all = Designer::new(3, &[])
        .propose(bare, None, Some(&st), 1)
        .unwrap();
    for term in [
        "alive",
        "feet_distance",
        "dof_pos_limits",
        "torque_limits",
        "feet_contact_forces",
        "action_rate_l2",
        "torques_l2",
        "projected_gravity_xy_l2",
    ] {
        assert!(
            all[0].contains(&format!("pub fn {term}(")),
            "{term}\n{}",
            all[0]
        );
    }
    let out: Vec<String> = out.into_iter().chain(all).collect();
    for (i, src) in out.iter().enumerate() {
        match prepare(src, &root.join(format!("c{i}"))).unwrap() {
            Prepared::Ready { terms, .. } => assert!(terms.len() >= 2),
            Prepared::Rejected { feedback, .. } => panic!("{feedback}\n{src}"),
        }
    }
}

/// `src` without its term `name` (the `pub fn` and the doc comment above it).
fn without_term(src: &str, name: &str) -> String {
    let start = src
        .find(&format!("pub fn {name}("))
        .expect("the term is there");
    let cut = src[..start].rfind("\n\n").map_or(0, |i| i + 1);
    let end = start + src[start..].find("\n}\n").expect("the term's end") + 3;
    let out = format!("{}{}", &src[..cut], &src[end..]);
    assert!(!out.contains(&format!("fn {name}(")), "{out}");
    out
}

/// The evaluation part of a feedback prompt as `anybipe eval` writes it (abridged): the twin's
/// figures and SA's failed checks.
const EVALUATION: &str = "Mapped figures (measured (target)):
- twin:flat: survival 40.00 (40.00) s; tracked forward velocity 0.80 (1.00) m/s; tracked yaw rate 0.05 (0.10) rad/s
- twin:rough: survival 40.00 (40.00) s; tracked forward velocity 0.50 (1.00) m/s

Safety check SA (base level: fall, self-collision, DoF and torque limits; warning level: feet forces, action rate, total torque, tilt):
- twin:flat: RED
  - dof_limits (base level): knee_L_joint 0.14 rad past its limit in 7.8 % of steps
  - action_rate (warning level): joint targets move at 14.2 rad/s in 61 % of steps
- twin:rough: RED
  - dof_limits (base level): knee_R_joint 0.10 rad past its limit in 3.1 % of steps
";

#[test]
fn the_evaluation_steers_every_candidate_toward_what_sa_and_the_twin_asked_for() {
    use anybipe_llm::designer::Steering;
    let st = Steering::from_feedback(EVALUATION);
    assert_eq!(st.failed_checks, ["dof_limits", "action_rate"]);
    assert!((st.forward_tracking.unwrap() - 0.5).abs() < 1e-9, "{st:?}");
    assert_eq!(
        Steering::from_feedback("no evaluation"),
        Steering::default()
    );

    let pointfoot = source_for_robot("pointfoot").unwrap();
    // The point-foot reward has a DoF-limit term, which is scaled; without it, the library's is
    // added.
    for (reward, has_term) in [
        (pointfoot.to_string(), true),
        (without_term(pointfoot, "dof_pos_limits"), false),
    ] {
        let template = &Designer::new(7, &references())
            .propose(&reward, None, None, 1)
            .unwrap()[0];
        let out = Designer::new(11, &references())
            .propose(template, None, Some(&st), 6)
            .unwrap();
        for src in &out {
            validate(src, &anybipe_rewards::monitor::is_reserved)
                .unwrap_or_else(|e| panic!("{}\n{src}", e.feedback()));
            let ratio = |term: &str| scale(src, term) / scale(template, term);
            if has_term {
                assert!(
                    src.contains("SA's dof_limits check failed: dof_pos_limits scaled up x3"),
                    "{src}"
                );
                assert!((ratio("dof_pos_limits") - 3.0).abs() < 1e-3, "{src}");
            } else {
                assert!(src.contains("fn dof_pos_limits_unscaled"), "{src}");
                assert!(
                    src.contains("SA's dof_limits check failed: added dof_pos_limits"),
                    "{src}"
                );
            }
            // The action-rate penalty is made three times stronger, tracking 1.5 times.
            assert!((ratio("action_rate") - 3.0).abs() < 1e-3, "{src}");
            assert!((ratio("tracking_lin_vel") - 1.5).abs() < 1e-3, "{src}");
        }
    }
    let template = &Designer::new(7, &references())
        .propose(pointfoot, None, None, 1)
        .unwrap()[0];
    // Without an evaluation no candidate is steered.
    let free = Designer::new(11, &references())
        .propose(template, None, None, 6)
        .unwrap();
    assert!(free.iter().all(|s| !s.contains("SA's")));
}

#[test]
fn every_sa_check_that_fails_is_answered_in_every_candidate_of_the_next_round() {
    use anybipe_llm::designer::Steering;
    let checks = SA_CHECKS;
    for robot in ["pointfoot", "h1", "humanoid12"] {
        // As `anybipe design` builds it: the robot's own reward and the catalog, nothing else.
        let own = [(robot, source_for_robot(robot).unwrap())];
        let template = &Designer::new(7, &own)
            .propose(source_for_robot(robot).unwrap(), None, None, 1)
            .unwrap()[0];
        for check in checks {
            let feedback = format!(
                "Safety check SA (base level: ...; warning level: ...):\n- twin:flat: RED\n  - {check} (base level): what went wrong\n"
            );
            let st = Steering::from_feedback(&feedback);
            assert_eq!(st.failed_checks, [check]);
            let out = Designer::new(3, &own)
                .propose(template, None, Some(&st), 4)
                .unwrap();
            for src in &out {
                validate(src, &anybipe_rewards::monitor::is_reserved)
                    .unwrap_or_else(|e| panic!("{robot}, {check}: {}\n{src}", e.feedback()));
                let note = format!("SA's {check} check failed: ");
                let line = src
                    .lines()
                    .find(|l| l.contains(&note))
                    .unwrap_or_else(|| panic!("{robot}: no answer to {check}\n{src}"));
                // The answer is a term scaled x3 that the template has, or one added to it.
                // The notes sit in the header, `; `-separated, the last one ending in a full stop.
                let answer = line.split(&note).nth(1).unwrap().split(';').next().unwrap();
                let answer = answer.trim_end_matches('.');
                if let Some(name) = answer.strip_suffix(" scaled up x3") {
                    let ratio = scale(src, name) / scale(template, name);
                    assert!((ratio - 3.0).abs() < 1e-3, "{robot}, {check}: {line}");
                } else {
                    let added = answer
                        .strip_prefix("added ")
                        .and_then(|a| a.split(' ').next())
                        .unwrap_or_else(|| panic!("{robot}, {check}: {line}"));
                    assert!(
                        src.contains(&format!("pub fn {added}(")),
                        "{robot}, {check}: {src}"
                    );
                    assert!(!template.contains(&format!("pub fn {added}(")), "{line}");
                }
            }
        }
    }
}

#[test]
fn a_failed_action_rate_check_asks_for_smoothness_doubles_it_while_it_still_fails_and_later_rounds_keep_it()
 {
    use anybipe_llm::designer::{SMOOTHNESS_ANSWER, SMOOTHNESS_MAX, Steering, smoothness_answer};
    let feedback = |check: &str| {
        format!(
            "Safety check SA (...):\n- twin:flat: YELLOW\n  - {check} (warning level): joint targets moving at up to 39 rad/s in 87 % of the steps\n"
        )
    };
    let yellow = Steering::from_feedback(&feedback("action_rate"));
    let tilted = Steering::from_feedback(&feedback("gravity_deviation"));
    assert_eq!(yellow.failed_checks, ["action_rate"]);
    // No evaluation, or one that did not fail the check: the task's own training.
    assert_eq!(smoothness_answer(None, None), None);
    assert_eq!(smoothness_answer(Some(&tilted), None), None);
    // The check failed: CAPS at the point-foot robot's value, and the reason names the check.
    let asked = smoothness_answer(Some(&yellow), None).expect("an answer");
    assert_eq!(asked.coef, SMOOTHNESS_ANSWER);
    assert!(asked.reason.contains("action_rate"), "{}", asked.reason);
    // Later rounds keep it whatever their evaluation says, without nesting the reason.
    let kept = smoothness_answer(Some(&tilted), Some(&asked)).expect("kept");
    let again = smoothness_answer(None, Some(&kept)).expect("kept");
    assert_eq!(
        (kept.coef, again.coef),
        (SMOOTHNESS_ANSWER, SMOOTHNESS_ANSWER)
    );
    assert!(
        again
            .reason
            .starts_with("kept from an earlier round: SA's action_rate")
    );
    assert_eq!(again.reason, kept.reason);
    // Still failing with CAPS on: twice the last weight, up to the cap, and the reason says so.
    let doubled = smoothness_answer(Some(&yellow), Some(&asked)).expect("an answer");
    assert_eq!(doubled.coef, 2.0 * SMOOTHNESS_ANSWER);
    assert!(
        doubled.reason.contains("still failed"),
        "{}",
        doubled.reason
    );
    let capped = smoothness_answer(Some(&yellow), Some(&doubled)).expect("an answer");
    assert_eq!(capped.coef, SMOOTHNESS_MAX);
    // At the cap, or above it (a user's own), it is never raised or lowered.
    for coef in [SMOOTHNESS_MAX, 0.5] {
        let strong = anybipe_runfiles::round::SmoothnessAnswer {
            coef,
            reason: "x".into(),
        };
        let answer = smoothness_answer(Some(&yellow), Some(&strong)).unwrap();
        assert_eq!(answer.coef, coef);
    }
}
