//! Bad robot and task files fail with errors that name the file, the key or name, and what was expected.
mod common;

use anybipe_sim::{LocomotionEnv, SimError, TaskConfig};
use common::*;
use std::path::{Path, PathBuf};

/// Copies the point-foot robot into `dir`, applying `edit` to its robot file and `edit_xml` to its MJCF.
fn robot_copy(
    dir: &Path,
    edit: impl Fn(String) -> String,
    edit_xml: impl Fn(String) -> String,
) -> PathBuf {
    let src = repo().join("robots/pointfoot");
    let toml = std::fs::read_to_string(src.join("robot.toml")).unwrap();
    let xml = std::fs::read_to_string(src.join("pointfoot.xml")).unwrap();
    std::fs::write(dir.join("robot.toml"), edit(toml)).unwrap();
    std::fs::write(dir.join("pointfoot.xml"), edit_xml(xml)).unwrap();
    dir.join("robot.toml")
}

fn build(task: &Path) -> Result<LocomotionEnv, SimError> {
    let (t, r) = TaskConfig::load(task)?;
    LocomotionEnv::new(t, r)
}

fn message(
    dir: &str,
    edit: impl Fn(String) -> String,
    edit_xml: impl Fn(String) -> String,
    extra: &str,
) -> String {
    let d = scratch(dir);
    let robot = robot_copy(&d, edit, edit_xml);
    let task = write_task_merged(&d, &robot, &[QUIET, extra]);
    match build(&task) {
        Ok(_) => panic!("{dir}: building should fail"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn missing_model_file_names_the_robot_file_and_the_model() {
    let m = message(
        "missing_model",
        |t| t.replace("model = \"pointfoot.xml\"", "model = \"nowhere.xml\""),
        |x| x,
        "",
    );
    assert!(
        m.contains("robot.toml")
            && m.contains("`model`")
            && m.contains("nowhere.xml")
            && m.contains("does not exist"),
        "{m}"
    );
}

#[test]
fn malformed_mjcf_names_the_model_file() {
    let m = message(
        "bad_xml",
        |t| t,
        |x| x.replacen("<worldbody>", "<worldbody><body name=\"oops\">", 1),
        "",
    );
    assert!(
        m.contains("pointfoot.xml") && m.contains("MuJoCo could not load the model"),
        "{m}"
    );
}

#[test]
fn unknown_joint_is_named_with_suggestions() {
    let m = message(
        "bad_joint",
        |t| t.replace("\"knee_L_joint\"", "\"kne_L_joint\""),
        |x| x,
        "",
    );
    assert!(
        m.contains("`joints`") && m.contains("joint `kne_L_joint`") && m.contains("pointfoot.xml"),
        "{m}"
    );
    assert!(
        m.contains("did you mean") && m.contains("`knee_L_joint`"),
        "{m}"
    );
}

#[test]
fn unknown_body_is_named() {
    let m = message(
        "bad_body",
        |t| t.replace("feet = [\"foot_L\"", "feet = [\"toe_L\""),
        |x| x,
        "",
    );
    assert!(m.contains("`feet`") && m.contains("body `toe_L`"), "{m}");
}

#[test]
fn wrong_number_of_gains_is_reported() {
    let m = message(
        "bad_gains",
        |t| t.replace("kp = 40.0", "kp = [40.0, 40.0, 40.0, 40.0, 40.0]"),
        |x| x,
        "",
    );
    assert!(
        m.contains("robot.toml") && m.contains("`kp` has 5 values, expected 6"),
        "{m}"
    );
}

#[test]
fn unknown_key_in_robot_file_is_an_error() {
    let m = message(
        "bad_robot_key",
        |t| format!("{t}\nkp_gain = 3.0\n"),
        |x| x,
        "",
    );
    assert!(m.contains("robot.toml") && m.contains("kp_gain"), "{m}");
}

#[test]
fn unknown_key_in_task_file_is_an_error_with_its_section() {
    let m = message(
        "bad_task_key",
        |t| t,
        |x| x,
        "[terrain]\nkind = \"flat\"\nlevelz = 3\n",
    );
    assert!(
        m.contains("task.toml") && m.contains("levelz") && m.contains("expected one of"),
        "{m}"
    );
}

#[test]
fn wrong_type_in_task_file_is_an_error() {
    let d = scratch("bad_task_type");
    let robot = repo().join("robots/pointfoot/robot.toml");
    let task = write_task(&d, &robot, "[env]\nnum_envs = \"many\"\n");
    let m = build(&task).err().expect("must fail").to_string();
    assert!(m.contains("task.toml") && m.contains("num_envs"), "{m}");
}

#[test]
fn invalid_value_names_its_key() {
    let d = scratch("bad_value");
    let robot = repo().join("robots/pointfoot/robot.toml");
    let task = write_task(&d, &robot, "[commands]\nlin_vel_x = [1.0, -1.0]\n");
    let m = build(&task).err().expect("must fail").to_string();
    assert!(
        m.contains("`commands.lin_vel_x`") && m.contains("low <= high"),
        "{m}"
    );
}

#[test]
fn missing_task_file_names_it() {
    let m = build(Path::new("/nonexistent/task.toml"))
        .err()
        .expect("must fail")
        .to_string();
    assert!(m.contains("/nonexistent/task.toml"), "{m}");
}

#[test]
fn servo_actuators_are_refused() {
    let m = message(
        "servo",
        |t| t,
        |x| {
            let start = x.find("<actuator>").expect("model has actuators");
            let end = x.find("</actuator>").expect("closed") + "</actuator>".len();
            format!(
                "{}<actuator><position name=\"servo\" joint=\"knee_L_joint\" kp=\"40\"/></actuator>{}",
                &x[..start],
                &x[end..]
            )
        },
        "",
    );
    assert!(
        m.contains("servo") && m.contains("knee_L_joint") && m.contains("<motor>"),
        "{m}"
    );
}
