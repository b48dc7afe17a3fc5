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
fn humanoid12_upper_body_is_welded_at_the_pose_an_equality_lock_holds() {
    use anybipe_sim::model::Locks;
    use anybipe_sim::{RobotModel, Terrain};
    use mujoco_rs::prelude::{MjData, MjtObjBase};
    let (mut t, r) = TaskConfig::load(&task("humanoid12_flat")).unwrap();
    t.env.num_envs = 1;
    t.domain_rand.push.enabled = false;
    let locked = r.locked_joints.clone();
    assert_eq!(locked.len(), 9, "waist and two arms");
    let terrain = Terrain::new(&t.terrain);
    let weld = RobotModel::build_with(&t, &r, &terrain, Locks::Weld).unwrap();
    let eq = RobotModel::build_with(&t, &r, &terrain, Locks::Equality).unwrap();
    // Welded: the locked joints and their constraints are gone, 9 degrees of freedom fewer.
    for n in &locked {
        assert!(
            weld.model.name_to_id(MjtObjBase::mjOBJ_JOINT, n).is_none(),
            "{n}"
        );
        assert!(
            eq.model.name_to_id(MjtObjBase::mjOBJ_JOINT, n).is_some(),
            "{n}"
        );
    }
    assert_eq!((weld.model.ffi().neq, eq.model.ffi().neq), (0, 9));
    assert_eq!(weld.model.ffi().nv + 9, eq.model.ffi().nv);
    assert_eq!(weld.model.ffi().nv, 6 + 12);
    // The same pose: with the legs bent to the default pose, every body of both models sits at
    // the same place.
    let place = |m: &RobotModel| {
        let mut d = MjData::new(m.model.clone());
        for j in &m.joints {
            d.qpos_mut()[j.qpos_adr] = j.default;
        }
        d.forward();
        (0..m.model.ffi().nbody as usize)
            .map(|b| {
                let name = m
                    .model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, b)
                    .unwrap_or("")
                    .to_string();
                (name, d.xpos()[b])
            })
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (pw, pe) = (place(&weld), place(&eq));
    assert_eq!(pw.len(), pe.len());
    for (name, x) in &pw {
        let y = pe[name];
        let gap = (0..3).map(|k| (x[k] - y[k]).abs()).fold(0.0, f64::max);
        assert!(
            gap < 1e-9,
            "body {name}: {x:?} welded, {y:?} locked by equality"
        );
    }
    // Stepping, the legs move and the upper body rides rigidly on the pelvis.
    let mut env = LocomotionEnv::new(t, r).unwrap();
    let m = env.robot().model.clone();
    let pelvis = m.name_to_id(MjtObjBase::mjOBJ_BODY, "pelvis").unwrap();
    let elbow = m
        .name_to_id(MjtObjBase::mjOBJ_BODY, "left_elbow_link")
        .unwrap();
    let mut d = MjData::new(m.clone());
    let offset = |qpos: &[f64], d: &mut MjData<std::sync::Arc<mujoco_rs::prelude::MjModel>>| {
        d.qpos_mut().copy_from_slice(qpos);
        d.forward();
        let (p, e, r) = (d.xpos()[pelvis], d.xpos()[elbow], d.xmat()[pelvis]);
        // The elbow in the pelvis frame: R^T (e - p).
        let v = [e[0] - p[0], e[1] - p[1], e[2] - p[2]];
        [0, 1, 2].map(|c| (0..3).map(|k| r[3 * k + c] * v[k]).sum::<f64>())
    };
    let start = offset(env.qpos(0), &mut d);
    let actions = vec![0.0; env.num_actions()];
    for _ in 0..25 {
        env.step(&actions);
        let now = offset(env.qpos(0), &mut d);
        let gap = (0..3)
            .map(|k| (now[k] - start[k]).abs())
            .fold(0.0, f64::max);
        assert!(
            gap < 1e-9,
            "the upper body moved against the pelvis by {gap} m"
        );
    }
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
