//! The evaluation's feedback text for the next design round, against its snapshot.
mod common;
use anybipe_eval::evaluation::{Request, evaluate};
use anybipe_rewards::reference;
use anybipe_runfiles::evaluation::Light;
use common::*;
use std::path::Path;

#[test]
fn the_feedback_text_matches_its_snapshot() {
    // Two robot logs (no physics, so the text is stable): one calm, one with a knee past its limit
    // and jittery actions; the training column from the fixture run.
    let (task, robot, model) = pointfoot();
    let d = dir("snapshot");
    let calm = d.join("calm.mcap");
    robot_log(&calm, &model, 100, |k, s| {
        s.command = [if k < 50 { 0.5 } else { 0.0 }, 0.0, 0.0]
    });
    let bad = d.join("bad.mcap");
    let upper = model.joints.last().unwrap().range[1];
    robot_log(&bad, &model, 100, |k, s| {
        s.command = [0.5, 0.0, 0.0];
        if (40..45).contains(&k) {
            s.joint_pos[0] = upper + 0.3;
        }
        s.action = vec![if k % 2 == 0 { 1.0 } else { -1.0 }; 6];
    });
    let reflection: anybipe_rewards::reflection::Reflection =
        serde_json::from_slice(&std::fs::read(fixture("reward_reflection.json")).unwrap()).unwrap();
    let reward = reference::for_robot("pointfoot").unwrap();
    let eval = evaluate(&Request {
        task: &task,
        robot: &robot,
        policy: None,
        reward: &reward,
        reads: &reads_of("pointfoot"),
        training: Some(&reflection),
        logs: &[calm, bad],
        out: &d,
    })
    .unwrap();
    let text = anybipe_eval::feedback::feedback(&eval);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/evaluation_feedback.md");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
    }
    let want =
        std::fs::read_to_string(&path).expect("snapshot exists (UPDATE_SNAPSHOTS=1 writes it)");
    assert_eq!(
        text, want,
        "the evaluation feedback changed; review and regenerate the snapshot"
    );
    assert_eq!(eval.light(), Light::Red);
}
