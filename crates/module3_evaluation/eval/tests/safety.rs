//! SA on hand-written robot logs: green on a calm one, and each failure named.
mod common;
use anybipe_eval::config::SafetyConfig;
use anybipe_eval::safety::assess;
use anybipe_eval::{Event, EventKind, Log};
use anybipe_runfiles::evaluation::{Level, Light, Status};
use common::*;

#[test]
fn sa_is_green_on_a_calm_log_and_names_each_failure() {
    let (_, _, model) = pointfoot();
    let cfg = SafetyConfig::default();
    let d = dir("sa");
    let calm = d.join("calm.mcap");
    robot_log(&calm, &model, 100, |_, _| {});
    let v = assess(&Log::read(&calm).unwrap(), &calm, &model, &cfg, 2.0).unwrap();
    // A log that lacks one of the robot's joints is refused by name, not checked on the rest.
    let mut renamed = Log::read(&calm).unwrap();
    let missing = renamed.meta.joint_names[0].clone();
    renamed.meta.joint_names[0] = "not_a_joint".into();
    let e = assess(&renamed, &calm, &model, &cfg, 2.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("no joint `{missing}`")), "{e}");
    assert_eq!(v.light, Light::Green, "{v:#?}");
    // `[safety] allowed` accepts exactly the names of the warnings SA runs.
    let warnings: Vec<&str> = v
        .checks
        .iter()
        .filter(|c| c.level == Level::Warning)
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(warnings, anybipe_eval::config::WARNING_CHECKS);
    // Self-collision and foot forces cannot be seen on this robot's log: not measurable, not passed.
    for name in ["self_collision", "feet_contact_forces"] {
        let c = v.checks.iter().find(|c| c.name == name).unwrap();
        assert_eq!(c.status, Status::NotMeasurable, "{name}");
    }
    // The knee (log index 0: the log lists joints in reverse) 0.3 rad past its upper limit for 5 steps.
    let over = d.join("over.mcap");
    let upper = model.joints.last().unwrap().range[1];
    robot_log(&over, &model, 100, |k, s| {
        if (40..45).contains(&k) {
            s.joint_pos[0] = upper + 0.3;
        }
    });
    let v = assess(&Log::read(&over).unwrap(), &over, &model, &cfg, 2.0).unwrap();
    assert_eq!(v.light, Light::Red);
    let c = v.failed().next().unwrap();
    assert_eq!(c.name, "dof_limits");
    assert_eq!(c.steps, 5);
    assert!((c.worst - 0.3).abs() < 1e-9 && (c.first_t.unwrap() - 0.8).abs() < 1e-9);
    assert!(c.detail.contains("knee_R_joint"), "{}", c.detail);
    // Jittery actions: a warning, yellow.
    let jitter = d.join("jitter.mcap");
    robot_log(&jitter, &model, 100, |k, s| {
        s.action = vec![if k % 2 == 0 { 1.0 } else { -1.0 }; 6];
    });
    let v = assess(&Log::read(&jitter).unwrap(), &jitter, &model, &cfg, 2.0).unwrap();
    assert_eq!(v.light, Light::Yellow);
    let failed: Vec<&str> = v.failed().map(|c| c.name.as_str()).collect();
    assert_eq!(failed, ["action_rate"]);
    // Jitter in 30 of 100 steps: a warning at the default 2 %, none where the task allows half
    // the steps (a median rule) for the action rate alone.
    let bursts = d.join("bursts.mcap");
    robot_log(&bursts, &model, 100, |k, s| {
        if (20..50).contains(&k) {
            s.action = vec![if k % 2 == 0 { 1.0 } else { -1.0 }; 6];
        }
    });
    let log = Log::read(&bursts).unwrap();
    let v = assess(&log, &bursts, &model, &cfg, 2.0).unwrap();
    assert_eq!(v.light, Light::Yellow);
    let (t, _) = task(
        "pointfoot_flat",
        "[safety]\nallowed = { action_rate = 0.5 }\n",
    );
    let median_rule = SafetyConfig::from_task(&t.path, t.safety.as_ref()).unwrap();
    assert_eq!(median_rule.allowed_for("action_rate"), 0.5);
    assert_eq!(median_rule.allowed_for("gravity_deviation"), 0.02);
    let v = assess(&log, &bursts, &model, &median_rule, 2.0).unwrap();
    assert_eq!(v.light, Light::Green, "{v:#?}");
    let c = v.checks.iter().find(|c| c.name == "action_rate").unwrap();
    assert!((c.share - 0.3).abs() < 0.02, "{}", c.share);
    // An operator stop fails the deployment, as the paper prescribes.
    let stopped = d.join("stopped.mcap");
    robot_log(&stopped, &model, 50, |_, _| {});
    let mut log = Log::read(&stopped).unwrap();
    log.events.push(Event {
        t: 0.7,
        kind: EventKind::OperatorStop,
        note: "wobbly".into(),
    });
    let v = assess(&log, &stopped, &model, &cfg, 1.0).unwrap();
    assert_eq!(v.light, Light::Red);
    assert!(
        v.checks[0]
            .detail
            .contains("stopped by the operator at 0.70 s")
    );
}
