//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe init`: a vendor's
//! model onboarded, checked and trained with the generic reward.
mod common;
use common::*;
use std::path::PathBuf;

#[test]
fn init_onboards_a_vendor_model_that_checks_and_trains_with_the_generic_reward() {
    let dir = PathBuf::from(tmp("cli_init"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("vendor")).unwrap();
    let model = dir.join("vendor/biped.xml");
    std::fs::copy(
        repo().join("crates/onboard/tests/fixtures/onboard_biped.xml"),
        &model,
    )
    .unwrap();
    let out = dir.join("robots/biped");
    let args = [
        "init",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("l_hip_pitch")
            && t.contains("joint actuatorfrcrange")
            && t.contains("feet      l_foot, r_foot (point feet)")
            && t.contains("locked    waist, l_shoulder, r_shoulder")
            && t.contains("confirm:"),
        "{t}"
    );
    let task = out.join("biped_flat.toml");
    let o = anybipe(&["check", task.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("(10 physics steps of 0.0020 s)"),
        "{}",
        text(&o)
    );
    let run = dir.join("run");
    let o = anybipe(&[
        "train",
        "--task",
        task.to_str().unwrap(),
        "--reward",
        "reference",
        "--iterations",
        "2",
        "--envs",
        "8",
        "--threads",
        "1",
        "--out",
        run.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("the generic point-foot reward (rewards/generic_point.rs)"),
        "{t}"
    );
    assert!(run.join("policy.onnx").is_file(), "{t}");
    // Once written, the files are kept unless --force.
    let o = anybipe(&args);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("robot.toml already exists (give --force"),
        "{}",
        text(&o)
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(anybipe(&forced).status.success());
}
