//! Left-right mirror maps: found from the models' geometry, and true to the physics (a robot driven
//! with mirrored actions from a symmetric start observes the mirror image of what the original
//! observes).
mod common;

use anybipe_sim::{LocomotionEnv, TaskConfig};
use common::*;

/// Two envs with the same symmetric start and a straight-ahead command.
fn twin_env(robot: &str, dir: &str) -> LocomotionEnv {
    let d = scratch(dir);
    let robot = repo().join(format!("robots/{robot}/robot.toml"));
    let task = write_task_merged(
        &d,
        &robot,
        &[
            QUIET,
            r#"
[env]
num_envs = 2
[commands]
heading_command = false
lin_vel_x = [0.6, 0.6]
lin_vel_y = [0.0, 0.0]
ang_vel_yaw = [0.0, 0.0]
standing_share = 0.0
"#,
        ],
    );
    let (t, r) = TaskConfig::load(&task).expect("task loads");
    LocomotionEnv::new(t, r).expect("env builds")
}

#[test]
fn the_point_foot_robots_joints_pair_left_with_right_and_roll_changes_sign() {
    let env = twin_env("pointfoot", "mirror_pairs");
    let m = env.mirror().expect("the point-foot robot is symmetric");
    assert_eq!(
        m.pairs,
        [
            "abad_L_joint <-> abad_R_joint (-)",
            "hip_L_joint <-> hip_R_joint (+)",
            "knee_L_joint <-> knee_R_joint (+)",
        ]
    );
    assert_eq!(m.actions.src, [3, 4, 5, 0, 1, 2]);
    assert_eq!(m.actions.sign, [-1.0, 1.0, 1.0, -1.0, 1.0, 1.0]);
    for p in [&m.policy, &m.privileged, &m.actions] {
        assert!(p.is_involution(), "{p:?}");
    }
    let names = &env.layout().policy;
    let at = |n: &str| names.iter().position(|x| x == n).unwrap();
    for (name, image, sign) in [
        ("base_lin_vel_y", "base_lin_vel_y", -1.0),
        ("base_ang_vel_x", "base_ang_vel_x", -1.0),
        ("base_ang_vel_y", "base_ang_vel_y", 1.0),
        ("projected_gravity_y", "projected_gravity_y", -1.0),
        ("command_ang_vel_yaw", "command_ang_vel_yaw", -1.0),
        ("dof_pos_knee_L_joint", "dof_pos_knee_R_joint", 1.0),
        ("dof_vel_abad_R_joint", "dof_vel_abad_L_joint", -1.0),
    ] {
        let i = at(name);
        assert_eq!(
            (m.policy.src[i], m.policy.sign[i]),
            (at(image), sign),
            "{name}"
        );
    }
    let critic = &env.layout().privileged;
    let f = critic
        .iter()
        .position(|x| x == "contact_force_foot_L_y")
        .unwrap();
    assert_eq!(critic[m.privileged.src[f]], "contact_force_foot_R_y");
    assert_eq!(m.privileged.sign[f], -1.0);
}

/// Drives env 0 with random actions and env 1 with their mirror images (through the action map
/// as `spoil` leaves it); returns the largest gap between env 1's observations and the mirror of
/// env 0's, over `steps` policy steps.
fn mirror_gap(robot: &str, dir: &str, spoil: fn(&mut anybipe_sim::env::Mirror)) -> f32 {
    let steps = 10;
    let mut env = twin_env(robot, &format!("{dir}_{robot}"));
    let right = env.mirror().expect("symmetric robot");
    let mut m = right.clone();
    spoil(&mut m);
    let (no, na) = (env.layout().num_obs(), env.num_actions());
    let mut rng = anybipe_rng::Rng::new(7, 1);
    let (mut worst, mut differ) = (0.0f32, 0.0f32);
    for _ in 0..steps {
        let a: Vec<f32> = (0..na).map(|_| 0.5 * rng.symmetric()).collect();
        let mut both = a.clone();
        m.actions.extend_rows(&a, &mut both);
        let out = env.step(&both);
        assert!(out.dones.iter().all(|d| !d), "{robot}: an episode ended");
        let mut image = Vec::new();
        right.policy.extend_rows(&out.obs[..no], &mut image);
        for (x, y) in image.iter().zip(&out.obs[no..2 * no]) {
            worst = worst.max((x - y).abs());
        }
        differ = differ.max(
            out.obs[..no]
                .iter()
                .zip(&out.obs[no..2 * no])
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max),
        );
    }
    // The two robots did move differently: the check compares unequal things.
    assert!(
        differ > 0.05,
        "{robot}: the two runs barely differ ({differ})"
    );
    worst
}

#[test]
fn a_mirrored_robot_observes_the_mirror_image() {
    // Chaos would make the two runs drift apart over time: 10 policy steps (0.2 s) stay within
    // float noise when the signs are right (MuJoCo computes the mirror world bit for bit here);
    // one wrong sign shows as an error of order 0.1-1.
    for robot in ["pointfoot", "humanoid12", "h1"] {
        let gap = mirror_gap(robot, "mirror_physics", |_| {});
        eprintln!("{robot}: largest gap {gap:e}");
        assert!(gap < 1e-2, "{robot}: mirrored observations differ by {gap}");
    }
}

#[test]
fn a_wrong_sign_breaks_the_mirror_image() {
    // The check above can fail: with the abad joints' sign flipped, the gap is large.
    let gap = mirror_gap("pointfoot", "mirror_wrong", |m| {
        m.actions.sign[0] = 1.0;
        m.actions.sign[3] = 1.0;
    });
    eprintln!("wrong abad sign: largest gap {gap}");
    assert!(gap > 0.1, "gap {gap}");
}

#[test]
fn an_asymmetric_default_pose_is_refused_by_name() {
    let d = scratch("mirror_asym");
    let src = repo().join("robots/pointfoot");
    for f in ["pointfoot.xml", "robot.toml"] {
        std::fs::copy(src.join(f), d.join(f)).unwrap();
    }
    let toml = std::fs::read_to_string(d.join("robot.toml"))
        .unwrap()
        .replace(
            "default_pose = [0.0, -0.25, 0.5, 0.0, -0.25, 0.5]",
            "default_pose = [0.1, -0.25, 0.5, 0.0, -0.25, 0.5]",
        );
    std::fs::write(d.join("robot.toml"), toml).unwrap();
    let task = write_task(&d, &d.join("robot.toml"), QUIET);
    let (t, r) = TaskConfig::load(&task).unwrap();
    let env = LocomotionEnv::new(t, r).unwrap();
    let e = env.mirror().unwrap_err().to_string();
    assert!(
        e.contains("robot.toml")
            && e.contains("default_pose")
            && e.contains("abad_L_joint")
            && e.contains("abad_R_joint"),
        "{e}"
    );
}
