//! `model::skip_unused_physics` may only make the step cheaper: every shipped robot, stepped with
//! and without it through a fall, swinging legs and pushes, follows the same trajectory to the
//! last bit.
mod common;

use anybipe_rng::Rng;
use anybipe_sim::model::skip_unused_physics;
use anybipe_sim::{RobotModel, TaskConfig, Terrain};
use common::*;
use mujoco_rs::prelude::*;

/// Drives `data` with a PD towards the default pose plus a per-joint sine whose amplitude grows over
/// the run (the robots fall within the first second and then thrash on the ground, many geoms in
/// contact), pushing the base now and then. The same `rng` seed drives both models, so their
/// inputs only differ if their states do.
fn drive(robot: &RobotModel, data: &mut MjData<&MjModel>, step: usize, rng: &mut Rng) {
    let amplitude = 0.0005 * step as f64;
    for (i, j) in robot.joints.iter().enumerate() {
        let target = j.default + amplitude * (0.02 * step as f64 + i as f64).sin();
        let tau = j.kp * (target - data.qpos()[j.qpos_adr]) - j.kd * data.qvel()[j.dof_adr];
        data.ctrl_mut()[j.actuator] = tau.clamp(-j.torque_limit, j.torque_limit) / j.gear;
    }
    if step % 200 == 100 {
        let v = robot.base_dof_adr;
        data.qvel_mut()[v] = rng.uniform(-1.0, 1.0) as f64;
        data.qvel_mut()[v + 1] = rng.uniform(-1.0, 1.0) as f64;
    }
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn skipping_unused_physics_leaves_every_trajectory_bit_for_bit_the_same() {
    for name in [
        "pointfoot_flat",
        "pointfoot_rough",
        "h1_flat",
        "humanoid12_flat",
    ] {
        let (t, r) = TaskConfig::load(&task(name)).expect("shipped task");
        let terrain = Terrain::new(&t.terrain);
        let robot = RobotModel::build(&t, &r, &terrain).expect("model");
        let full: &MjModel = &robot.model;
        let mut lean_model = (*robot.model).clone();
        skip_unused_physics(&mut lean_model);
        assert_ne!(
            lean_model.opt().disableflags,
            full.opt().disableflags,
            "{name}: something is skipped"
        );
        let mut a = MjData::new(full);
        let mut b = MjData::new(&lean_model);
        // A tile in the middle of the grid on rough ground (its third row), the origin on flat.
        let [x, y, _] = terrain.origin(2, 1);
        for d in [&mut a, &mut b] {
            let q = d.qpos_mut();
            q[robot.base_qpos_adr] = x;
            q[robot.base_qpos_adr + 1] = y;
            q[robot.base_qpos_adr + 2] =
                terrain.max_height_near(x, y, 0.5) + r.nominal_base_height + 0.02;
            for j in &robot.joints {
                d.qpos_mut()[j.qpos_adr] = j.default;
            }
        }
        let (mut rng_a, mut rng_b) = (Rng::new(7, 0), Rng::new(7, 0));
        let mut contacts = 0usize;
        let mut sensors_moved = false;
        for step in 0..3000 {
            drive(&robot, &mut a, step, &mut rng_a);
            drive(&robot, &mut b, step, &mut rng_b);
            a.step();
            b.step();
            contacts += a.ffi().ncon as usize;
            sensors_moved |= a.sensordata().iter().any(|x| *x != 0.0);
            assert_eq!(
                bits(a.qpos()),
                bits(b.qpos()),
                "{name}: qpos at step {step}"
            );
            assert_eq!(
                bits(a.qvel()),
                bits(b.qvel()),
                "{name}: qvel at step {step}"
            );
            assert_eq!(
                a.ffi().ncon,
                b.ffi().ncon,
                "{name}: contacts at step {step}"
            );
        }
        // The run went through contacts, and the full model's sensors did work the lean one skipped.
        assert!(
            contacts > 3000,
            "{name}: only {contacts} contacts in the run"
        );
        if full.ffi().nsensordata > 0 {
            assert!(
                sensors_moved,
                "{name}: the full model's sensors never moved"
            );
            assert!(
                b.sensordata().iter().all(|x| *x == 0.0),
                "{name}: the lean model still computes its sensors"
            );
        }
    }
}
