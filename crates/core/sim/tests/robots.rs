//! The shipped robots and a user's URDF load, resolve and simulate.
mod common;

use anybipe_sim::{LocomotionEnv, TaskConfig};
use common::*;

fn env_of(task: &std::path::Path) -> LocomotionEnv {
    let (mut t, r) = TaskConfig::load(task).expect("task loads");
    t.env.num_envs = 2;
    LocomotionEnv::new(t, r).expect("env builds")
}

#[test]
fn shipped_tasks_build_with_the_expected_layouts() {
    let cases = [
        ("pointfoot_flat", 6, 30),
        ("pointfoot_rough", 6, 30),
        ("h1_flat", 10, 41),
        ("humanoid12_flat", 12, 47),
    ];
    for (name, dof, obs) in cases {
        let env = env_of(&task(name));
        assert_eq!(env.num_actions(), dof, "{name}");
        assert_eq!(
            env.layout().num_obs(),
            obs,
            "{name}: policy observation size"
        );
        assert_eq!(
            env.layout().policy.len(),
            env.output().obs.len() / env.num_envs()
        );
        assert_eq!(
            env.layout().privileged.len(),
            env.output().privileged_obs.len() / env.num_envs()
        );
    }
    // h1 follows unitree_rl_gym: 41 observations without base linear velocity.
    let h1 = env_of(&task("h1_flat"));
    assert!(
        !h1.layout()
            .policy
            .iter()
            .any(|n| n.starts_with("base_lin_vel"))
    );
    assert!(h1.layout().privileged.iter().any(|n| n == "base_lin_vel_x"));
    // The rough task's critic sees 17 x 11 height samples.
    let rough = env_of(&task("pointfoot_rough"));
    assert_eq!(
        rough
            .layout()
            .privileged
            .iter()
            .filter(|n| n.starts_with("height_"))
            .count(),
        187
    );
}

#[test]
fn shipped_robots_match_their_spec_figures() {
    let pf = env_of(&task("pointfoot_flat"));
    let m = pf.robot().total_mass;
    assert!((14.0..24.0).contains(&m), "point-foot mass {m}");
    assert!(
        pf.robot()
            .joints
            .iter()
            .all(|j| j.torque_limit == 80.0 && j.kp == 40.0 && j.kd == 1.5)
    );
    let h1 = env_of(&task("h1_flat"));
    assert!(
        (40.0..60.0).contains(&h1.robot().total_mass),
        "h1 mass {}",
        h1.robot().total_mass
    );
    let knee = h1
        .robot()
        .joints
        .iter()
        .find(|j| j.name == "left_knee_joint")
        .unwrap();
    assert!(knee.torque_limit >= 300.0 && knee.kp == 200.0);
}

#[test]
fn humanoid12_upper_body_stays_locked() {
    let (mut t, r) = TaskConfig::load(&task("humanoid12_flat")).unwrap();
    t.env.num_envs = 1;
    t.domain_rand.push.enabled = false;
    let locked = r.locked_joints.clone();
    assert_eq!(locked.len(), 9, "waist and two arms");
    let mut env = LocomotionEnv::new(t, r).unwrap();
    let model = env.robot().model.clone();
    let adrs: Vec<usize> = locked
        .iter()
        .map(|n| {
            let j = model
                .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_JOINT, n)
                .expect("locked joint exists in the model");
            model.jnt_qposadr()[j] as usize
        })
        .collect();
    assert_eq!(
        model.ffi().neq as usize,
        9,
        "one equality constraint per locked joint"
    );
    let actions = vec![0.0; env.num_actions()];
    for _ in 0..25 {
        env.step(&actions);
        for (name, &a) in locked.iter().zip(&adrs) {
            let q = env.qpos(0)[a];
            assert!(q.abs() < 0.05, "locked joint {name} moved to {q}");
        }
    }
    // The robot is not frozen as a whole: its legs move while the arms stay locked.
    assert!(
        env.state(0).dof_vel.iter().any(|v| v.abs() > 1e-3),
        "the legs did move"
    );
    // The policy never sees the locked joints.
    assert!(
        !env.layout()
            .policy
            .iter()
            .any(|n| n.contains("shoulder") || n.contains("waist") || n.contains("elbow"))
    );
}

#[test]
fn a_urdf_gets_a_floating_base_and_motors() {
    let d = scratch("urdf");
    let robot = repo().join("crates/core/sim/tests/fixtures/two_link_biped.toml");
    let task = write_task(&d, &robot, QUIET);
    let (t, r) = TaskConfig::load(&task).unwrap();
    let mut env = LocomotionEnv::new(t, r).expect("URDF robot builds");
    let model = env.robot().model.clone();
    assert_eq!(
        model.ffi().nu as usize,
        4,
        "one motor added per actuated joint"
    );
    assert_eq!(env.num_actions(), 4);
    let free = model.body_jntadr()[env.robot().base_body] as usize;
    assert_eq!(
        model.jnt_type()[free],
        mujoco_rs::mujoco_c::mjtJoint::mjJNT_FREE,
        "floating base added"
    );
    // Big actions saturate the motors at the robot file's torque limit: the added actuators drive the joints.
    let actions = vec![50.0; env.num_envs() * 4];
    env.step(&actions);
    for i in 0..env.num_envs() {
        for tau in &env.state(i).torques {
            assert!(
                (tau.abs() - 30.0).abs() < 1e-4,
                "torque {tau} should be clipped to 30"
            );
        }
    }
    // The base moves freely: after a few steps it has left its spawn pose.
    let z0 = env.state(0).base_pos[2];
    for _ in 0..20 {
        env.step(&vec![0.0; env.num_envs() * 4]);
    }
    assert!(env.state(0).base_pos[2] != z0);
}
