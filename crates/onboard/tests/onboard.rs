//! `anybipe init`'s inference on models written the way vendors write theirs: the written robot
//! file loads, its starter task builds and steps, and every guess is the one the model implies.
#[path = "../../dev/paths.rs"]
mod common;
use anybipe_onboard as onboard;
use anybipe_onboard::{OnboardError, Options, TorqueSource};
use anybipe_sim::config::FootShape;
use anybipe_sim::{LocomotionEnv, RobotConfig, TaskConfig};
use common::{repo, scratch};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    repo().join("crates/onboard/tests/fixtures").join(name)
}

/// The fixture biped written into `dir`, its sphere feet swapped for boxes when `flat`.
fn biped(dir: &Path, flat: bool) -> PathBuf {
    let mut xml = std::fs::read_to_string(fixture("onboard_biped.xml")).unwrap();
    if flat {
        for side in ["l", "r"] {
            xml = xml.replace(
                &format!("<geom name=\"{side}_sole\" type=\"sphere\" size=\"0.03\""),
                &format!("<geom name=\"{side}_sole\" type=\"box\" size=\"0.09 0.04 0.015\" pos=\"0.03 0 -0.015\""),
            );
        }
    }
    let path = dir.join("vendor").join("onboard_biped.xml");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, xml).unwrap();
    path
}

fn init(model: &Path, out: &Path) -> Result<onboard::Written, OnboardError> {
    onboard::init(&Options {
        model: model.into(),
        out: out.into(),
        name: "testbot".into(),
        force: false,
    })
}

/// Loads the starter task, builds the env and steps it with zero actions; returns the task.
fn steps(task: &Path) -> TaskConfig {
    let (mut t, r) = TaskConfig::load(task).unwrap();
    t.env.num_envs = 2;
    t.env.threads = 1;
    let mut env = LocomotionEnv::new(t.clone(), r).unwrap();
    for _ in 0..20 {
        env.step(&vec![0.0; env.num_envs() * env.num_actions()]);
    }
    assert!(env.state(0).base_pos.iter().all(|x| x.is_finite()));
    t
}

#[test]
fn a_biped_with_arms_gets_its_legs_feet_pose_locks_and_height() {
    let d = scratch("onboard_arms");
    let model = biped(&d, false);
    let out = d.join("robots").join("testbot");
    let w = init(&model, &out).unwrap();
    let g = &w.guess;
    let names: Vec<&str> = g.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "l_hip_roll",
            "l_hip_pitch",
            "l_knee",
            "r_hip_roll",
            "r_hip_pitch",
            "r_knee"
        ]
    );
    assert_eq!(g.base_body, "pelvis");
    assert_eq!(g.feet, ["l_foot", "r_foot"]);
    assert_eq!(g.foot_shape, FootShape::Point);
    assert_eq!(g.locked, ["waist", "l_shoulder", "r_shoulder"]);
    assert_eq!(g.passive, ["l_ankle", "r_ankle"]);
    assert_eq!(g.loops, ["joint l_ankle-r_ankle"]);
    assert_eq!(g.pose_source, "keyframe `home`");
    let pose: Vec<f64> = g.joints.iter().map(|j| j.default).collect();
    assert_eq!(pose, [0.0, -0.3, 0.6, 0.0, -0.3, 0.6]);
    let limits: Vec<(f64, TorqueSource)> = g.joints[..3]
        .iter()
        .map(|j| (j.torque_limit, j.torque_source))
        .collect();
    assert_eq!(
        limits,
        [
            (50.0, TorqueSource::CtrlRangeTimesGear),
            (60.0, TorqueSource::JointForceRange),
            (80.0, TorqueSource::ActuatorForceRange),
        ]
    );
    assert_eq!(g.joints[2].range, Some([0.0, 2.5]));
    assert!(g.upper_bodies.starts_with(&["pelvis".to_string()]));
    assert!(g.leg_bodies.contains(&"l_shin".to_string()));
    // Geometric height 0.653 m; under PD the legs give a little.
    assert!(
        (g.geometric_height - 0.653).abs() < 0.005,
        "{}",
        g.geometric_height
    );
    let h = w.settle.height;
    assert!(h > 0.60 && h < 0.66, "settled at {h}");
    assert_eq!(w.settle.sim_dt, 0.002);
    // The written robot file loads as written, with the measured height and a relative model path.
    let robot = RobotConfig::load(&w.robot_file).unwrap();
    assert_eq!(robot.model, PathBuf::from("../../vendor/onboard_biped.xml"));
    assert!((robot.nominal_base_height - h).abs() < 1e-3);
    assert_eq!(robot.foot_shape, Some(FootShape::Point));
    assert_eq!(robot.locked_joints, ["waist", "l_shoulder", "r_shoulder"]);
    // The starter task follows the model's step and keeps a 50 Hz policy.
    let t = steps(&w.task_file);
    assert_eq!((t.env.sim_dt, t.env.decimation), (0.002, 10));
    assert_eq!(w.task_file, out.join("testbot_flat.toml"));
    // The table says what it guessed.
    let table = onboard::summary(&w.guess, &w.settle);
    assert!(
        table.contains("keyframe `home`") && table.contains("ctrlrange x gear"),
        "{table}"
    );
}

#[test]
fn box_feet_are_flat_and_the_robot_stands_on_them() {
    let d = scratch("onboard_flat");
    let model = biped(&d, true);
    let w = init(&model, &d.join("out")).unwrap();
    assert_eq!(w.guess.foot_shape, FootShape::Flat);
    assert_eq!(w.guess.feet, ["l_foot", "r_foot"]);
    // The passive ankle keeps the sole square to the shin, 0.3 rad pitched: a corner goes lower.
    let h = w.guess.geometric_height;
    assert!(h > 0.653 && h < 0.70, "{h}");
    steps(&w.task_file);
}

#[test]
fn a_urdf_root_link_becomes_the_base_and_every_joint_a_motor() {
    let d = scratch("onboard_urdf");
    let model = d.join("two_link_biped.urdf");
    // The simulator's own URDF fixture (its robot-file tests load it too).
    let urdf = repo().join("crates/core/sim/tests/fixtures/two_link_biped.urdf");
    std::fs::copy(urdf, &model).unwrap();
    let w = init(&model, &d.join("out")).unwrap();
    let g = &w.guess;
    assert_eq!(g.base_body, "base");
    assert!(!g.base_has_free_joint);
    assert_eq!(g.joints.len(), 4);
    assert_eq!(g.feet, ["left_foot", "right_foot"]);
    assert_eq!(g.foot_shape, FootShape::Point);
    assert!(g.pose_source.starts_with("qpos0"));
    assert!(
        g.joints
            .iter()
            .all(|j| j.torque_source == TorqueSource::Unlimited)
    );
    // Straight legs: 0.06 + 0.5 + 0.03 m.
    assert!(
        (g.geometric_height - 0.59).abs() < 0.01,
        "{}",
        g.geometric_height
    );
    steps(&w.task_file);
}

#[test]
fn refused_inputs_name_the_file_and_the_reason() {
    let d = scratch("onboard_refused");
    let text = d.join("notes.txt");
    std::fs::write(&text, "hello").unwrap();
    let e = init(&text, &d.join("a")).unwrap_err().to_string();
    assert!(
        e.contains("notes.txt") && e.contains("not a robot model"),
        "{e}"
    );
    let bad = d.join("bad.xml");
    std::fs::write(&bad, "<mujoco><worldbody><body></mujoco>").unwrap();
    let e = init(&bad, &d.join("b")).unwrap_err().to_string();
    assert!(
        e.contains("bad.xml") && e.contains("not a robot model"),
        "{e}"
    );
    let xml = std::fs::read_to_string(fixture("onboard_biped.xml")).unwrap();
    let fixed = d.join("fixed.xml");
    let k = xml.find("<keyframe>").unwrap();
    let fixed_xml = format!("{}</mujoco>\n", &xml[..k]).replace("<freejoint/>", "");
    std::fs::write(&fixed, fixed_xml).unwrap();
    let e = init(&fixed, &d.join("c")).unwrap_err().to_string();
    assert!(e.contains("fixed.xml") && e.contains("no free base"), "{e}");
    let a = xml.find("<actuator>").unwrap();
    let b = xml.find("</actuator>").unwrap() + "</actuator>".len();
    let idle = d.join("idle.xml");
    std::fs::write(&idle, format!("{}{}", &xml[..a], &xml[b..])).unwrap();
    let e = init(&idle, &d.join("e")).unwrap_err().to_string();
    assert!(e.contains("idle.xml") && e.contains("no actuators"), "{e}");
    // An existing robot file is kept unless forced.
    let model = biped(&d, false);
    let out = d.join("kept");
    init(&model, &out).unwrap();
    let e = init(&model, &out).unwrap_err().to_string();
    assert!(e.contains("robot.toml") && e.contains("--force"), "{e}");
    onboard::init(&Options {
        model,
        out,
        name: "testbot".into(),
        force: true,
    })
    .unwrap();
}

#[test]
fn a_robot_files_feet_pick_the_generic_reward_variant() {
    let d = scratch("onboard_shape");
    for (flat, shape) in [(false, FootShape::Point), (true, FootShape::Flat)] {
        let model = biped(&d, flat);
        let out = d.join(format!("out_{flat}"));
        let w = init(&model, &out).unwrap();
        let mut robot = RobotConfig::load(&w.robot_file).unwrap();
        assert_eq!(onboard::robot_foot_shape(&robot).unwrap(), shape);
        // Without the key the geoms decide; the key wins over them.
        robot.foot_shape = None;
        assert_eq!(onboard::robot_foot_shape(&robot).unwrap(), shape);
        robot.foot_shape = Some(FootShape::Flat);
        assert_eq!(onboard::robot_foot_shape(&robot).unwrap(), FootShape::Flat);
    }
    let shipped = RobotConfig::load(&repo().join("robots/pointfoot/robot.toml")).unwrap();
    assert_eq!(
        onboard::robot_foot_shape(&shipped).unwrap(),
        FootShape::Point
    );
    let h1 = RobotConfig::load(&repo().join("robots/h1/robot.toml")).unwrap();
    assert_eq!(onboard::robot_foot_shape(&h1).unwrap(), FootShape::Flat);
}

#[test]
fn passive_joints_start_at_the_keyframe_the_pose_came_from() {
    let d = scratch("onboard_passive");
    let model = biped(&d, false);
    // The model's author closes the ankles at 0.1 rad in `home` (qpos0 has them at 0).
    let xml = std::fs::read_to_string(&model).unwrap().replace(
        "0 -0.3 0.6 0  0 -0.3 0.6 0  0  0.2 0.2",
        "0 -0.3 0.6 0.1  0 -0.3 0.6 0.1  0  0.2 0.2",
    );
    std::fs::write(&model, xml).unwrap();
    let w = init(&model, &d.join("out")).unwrap();
    let mut robot = RobotConfig::load(&w.robot_file).unwrap();
    assert_eq!(robot.passive_keyframe.as_deref(), Some("home"));
    // A model with a closed loop keeps its own step: its loop's solver settings were tuned at it.
    assert_eq!(w.guess.sim_dt, None);
    assert!(
        !std::fs::read_to_string(&w.task_file)
            .unwrap()
            .contains("\nsim_dt")
    );
    let ankle = |robot: &RobotConfig| {
        let (mut t, _) = TaskConfig::load(&w.task_file).unwrap();
        t.env.num_envs = 1;
        t.env.threads = 1;
        let env = LocomotionEnv::new(t, robot.clone()).unwrap();
        let m = &env.robot().model;
        let j = m
            .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_JOINT, "l_ankle")
            .unwrap();
        m.qpos0()[m.jnt_qposadr()[j] as usize]
    };
    assert!((ankle(&robot) - 0.1).abs() < 1e-12, "reset at the keyframe");
    robot.passive_keyframe = None;
    assert_eq!(ankle(&robot), 0.0, "without the key: qpos0");
    // A keyframe the model does not have is refused by the key, with the ones it has.
    robot.passive_keyframe = Some("hom".into());
    let (t, _) = TaskConfig::load(&w.task_file).unwrap();
    let e = LocomotionEnv::new(t, robot).err().unwrap().to_string();
    assert!(
        e.contains("passive_keyframe") && e.contains("`hom`") && e.contains("`home`"),
        "{e}"
    );
}

#[test]
fn a_flat_footed_model_without_a_keyframe_gets_bent_knees_flat_feet_and_the_humanoid_recipe() {
    let d = scratch("onboard_bend");
    let model = biped(&d, true);
    // As vendors often ship them: no keyframe (qpos0 has straight legs) and motors on the ankles.
    let mut xml = std::fs::read_to_string(&model).unwrap();
    for (from, to) in [("<keyframe>", "</keyframe>"), ("<equality>", "</equality>")] {
        let a = xml.find(from).unwrap();
        let b = xml.find(to).unwrap() + to.len();
        xml.replace_range(a..b, "");
    }
    let motors = "<motor name=\"l_ankle\" joint=\"l_ankle\" ctrlrange=\"-30 30\"/>\n    <motor name=\"r_ankle\" joint=\"r_ankle\" ctrlrange=\"-30 30\"/>\n  </actuator>";
    xml = xml.replace("</actuator>", motors);
    std::fs::write(&model, xml).unwrap();
    let w = init(&model, &d.join("out")).unwrap();
    let g = &w.guess;
    assert!(g.pose_source.starts_with("qpos0"), "{}", g.pose_source);
    let pose: Vec<(&str, f64)> = g
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.default))
        .collect();
    // The knees bend the way their range allows (0..2.5), the hip and ankle pitch joints (axes
    // parallel to the knee's) give half of it back each; the hip roll stays.
    assert_eq!(
        pose,
        [
            ("l_hip_roll", 0.0),
            ("l_hip_pitch", -0.15),
            ("l_knee", 0.3),
            ("l_ankle", -0.15),
            ("r_hip_roll", 0.0),
            ("r_hip_pitch", -0.15),
            ("r_knee", 0.3),
            ("r_ankle", -0.15),
        ]
    );
    assert!(
        g.notes.iter().any(|n| n.contains("bends each knee")),
        "{:?}",
        g.notes
    );
    // The pitch axes are parallel, so hip + knee + ankle = 0 keeps each sole level; the base sits
    // 0.3 (cos 0.15 - 1) x 2 = 6.7 mm lower than on straight legs (0.680 m).
    let h = g.geometric_height;
    assert!((h - 0.6733).abs() < 1e-3, "{h}");
    assert!(w.settle.height < 0.68, "settled at {}", w.settle.height);
    // A flat-footed robot's starter task is the humanoid recipe of tasks/h1_flat.toml.
    let text = std::fs::read_to_string(&w.task_file).unwrap();
    for key in [
        "only_positive_rewards = true",
        "gait_clock = true",
        "schedule = \"fixed\"",
        "use_data_augmentation = true",
    ] {
        assert!(text.contains(key), "{key} missing:\n{text}");
    }
    // The model steps at 0.002 s and has no closed loop: settled at 0.005 s it stands at the same
    // height, so the task trains at 0.005 s (2.5x less physics) and says so.
    assert_eq!(g.sim_dt, Some(onboard::COARSE_DT));
    assert!(text.contains("\nsim_dt = 0.005\n"), "{text}");
    assert!(
        g.notes
            .iter()
            .any(|n| n.starts_with("sim_dt = 0.005 s") && n.contains("0.002 s")),
        "{:?}",
        g.notes
    );
    let (t, _) = TaskConfig::load(&w.task_file).unwrap();
    assert_eq!((t.env.sim_dt, t.env.decimation), (0.005, 4));
    steps(&w.task_file);
}
