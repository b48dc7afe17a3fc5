//! legged_gym semantics of the batched environment, on real MuJoCo.
mod common;

use anybipe_sim::{LocomotionEnv, TaskConfig, Termination};
use anybipe_state::{RewardFn, State};
use common::*;
use std::sync::Arc;

fn quiet_env(robot: &str, extra: &str, dir: &str) -> LocomotionEnv {
    let d = scratch(dir);
    let robot = repo().join(format!("robots/{robot}/robot.toml"));
    let task = write_task_merged(&d, &robot, &[QUIET, extra]);
    let (t, r) = TaskConfig::load(&task).expect("task loads");
    LocomotionEnv::new(t, r).expect("env builds")
}

fn run(env: &mut LocomotionEnv, steps: usize, seed: u64) -> Vec<f32> {
    let n = env.num_envs() * env.num_actions();
    let mut rng = anybipe_rng::Rng::new(seed, 99);
    let mut trace = Vec::new();
    for _ in 0..steps {
        let actions: Vec<f32> = (0..n).map(|_| rng.symmetric()).collect();
        let out = env.step(&actions);
        trace.extend_from_slice(out.obs);
        trace.extend_from_slice(out.rewards);
    }
    trace
}

const NOISY: &str = r#"
[env]
num_envs = 6
seed = 5
threads = 1
[domain_rand]
model_variants = 3
friction = { enabled = true, range = [0.5, 1.25] }
added_mass = { enabled = true, range = [-1.0, 2.0] }
push = { enabled = true, interval_s = 0.2, max_vel_xy = 1.0 }
action_latency = { enabled = true, range = [0, 2] }
"#;

fn noisy_env(threads: usize, seed: u64) -> LocomotionEnv {
    let d = scratch(&format!("noisy_{threads}_{seed}"));
    let robot = repo().join("robots/pointfoot/robot.toml");
    let task = write_task(&d, &robot, NOISY);
    let (mut t, r) = TaskConfig::load(&task).unwrap();
    t.env.threads = threads;
    t.env.seed = seed;
    LocomotionEnv::new(t, r).unwrap()
}

#[test]
fn same_seed_same_trajectory_at_any_thread_count() {
    let a = run(&mut noisy_env(1, 5), 60, 1);
    let b = run(&mut noisy_env(1, 5), 60, 1);
    let c = run(&mut noisy_env(2, 5), 60, 1);
    let other = run(&mut noisy_env(1, 6), 60, 1);
    assert_eq!(a, b, "one thread, same seed");
    assert_eq!(
        a, c,
        "two threads give the same result: every env owns its random stream"
    );
    assert_ne!(a, other, "another seed differs");
}

#[test]
fn episodes_end_by_time_out_apart_from_failure() {
    // A humanoid under PD stays up for a fraction of a second: a 0.4 s episode ends by time-out.
    let mut env = quiet_env("h1", "[env]\nepisode_length_s = 0.4\n", "timeout");
    let zeros = vec![0.0; env.num_envs() * env.num_actions()];
    let mut timeouts = 0;
    for step in 1..=20 {
        let out = env.step(&zeros);
        if step < 20 {
            assert!(
                out.dones.iter().all(|d| !d),
                "no env ends before the time-out (step {step})"
            );
        } else {
            assert!(out.dones.iter().all(|d| *d) && out.time_outs.iter().all(|t| *t));
            timeouts = out
                .finished
                .iter()
                .filter(|f| f.cause == Termination::TimeOut)
                .count();
            assert!(
                out.finished
                    .iter()
                    .all(|f| f.steps == 20 && (f.survival_s - 0.4).abs() < 1e-5)
            );
        }
    }
    assert_eq!(timeouts, env.num_envs());
    // After the reset the episode clock starts again.
    assert_eq!(env.state(0).episode_step, 0);
}

#[test]
fn a_falling_robot_fails_and_is_not_a_time_out() {
    // The point-foot robot cannot stand on PD alone: it topples within seconds.
    let mut env = quiet_env("pointfoot", "", "fall");
    let zeros = vec![0.0; env.num_envs() * env.num_actions()];
    let mut failures = Vec::new();
    for _ in 0..250 {
        let out = env.step(&zeros);
        for (i, f) in out.finished.iter().enumerate() {
            assert!(
                out.dones[f.env] && !out.time_outs[f.env],
                "finished {i} flagged as failure"
            );
            failures.push(f.cause.clone());
        }
    }
    assert!(!failures.is_empty());
    assert!(
        failures
            .iter()
            .all(|c| matches!(c, Termination::Orientation | Termination::Contact(_))),
        "{failures:?}"
    );
}

#[test]
fn pd_torques_are_clipped_and_actions_scaled() {
    let mut env = quiet_env("pointfoot", "", "pd");
    let n = env.num_actions();
    // Zero action holds the default pose: torque near zero at the spawn pose.
    env.step(&vec![0.0; env.num_envs() * n]);
    let tau0: f32 = env.state(0).torques.iter().map(|t| t.abs()).sum::<f32>() / n as f32;
    // A large action saturates at the 80 N m limit.
    env.step(&vec![20.0; env.num_envs() * n]);
    for t in &env.state(0).torques {
        assert!((t.abs() - 80.0).abs() < 1e-3, "torque {t}");
    }
    assert!(
        tau0 < 40.0,
        "holding the default pose needs moderate torque, got {tau0}"
    );
    // Actions above clip_actions are clipped before scaling.
    let mut clipped = quiet_env("pointfoot", "[env]\nclip_actions = 0.1\n", "clip");
    clipped.step(&vec![5.0; clipped.num_envs() * n]);
    assert!(
        clipped
            .state(0)
            .actions
            .iter()
            .all(|a| (*a - 0.1).abs() < 1e-6)
    );
}

#[test]
fn action_latency_delays_the_applied_action() {
    let n_act = 6;
    let mut now = quiet_env("pointfoot", "", "lat0");
    let mut late = quiet_env(
        "pointfoot",
        "[domain_rand.action_latency]\nenabled = true\nrange = [2, 2]\n",
        "lat2",
    );
    let big = vec![3.0; now.num_envs() * n_act];
    now.step(&big);
    late.step(&big);
    let zero = quiet_env("pointfoot", "", "lat_zero");
    let mut zero = zero;
    zero.step(&vec![0.0; zero.num_envs() * n_act]);
    // With two steps of latency the first step still applies the zero action of the past.
    assert_eq!(late.state(0).torques, zero.state(0).torques);
    assert_ne!(now.state(0).torques, zero.state(0).torques);
}

#[test]
fn commands_are_resampled_on_the_timer() {
    let mut env = quiet_env(
        "h1",
        "[commands]\nresampling_time = 0.2\nheading_command = false\nzero_threshold = 0.0\n[env]\nepisode_length_s = 5.0\n",
        "commands",
    );
    let zeros = vec![0.0; env.num_envs() * env.num_actions()];
    let first = env.state(0).commands;
    for _ in 0..9 {
        env.step(&zeros);
        assert_eq!(env.state(0).commands, first, "unchanged before 10 steps");
    }
    env.step(&zeros);
    assert_ne!(env.state(0).commands, first, "resampled at 0.2 s");
    let c = env.state(0).commands;
    assert!(c[0].abs() <= 1.0 && c[1].abs() <= 1.0 && c[2].abs() <= 1.0);
}

#[test]
fn pushes_set_the_base_velocity_at_intervals() {
    let mut env = quiet_env(
        "h1",
        "[domain_rand.push]\nenabled = true\ninterval_s = 0.1\nmax_vel_xy = 1.5\n",
        "push",
    );
    let zeros = vec![0.0; env.num_envs() * env.num_actions()];
    let mut speeds = Vec::new();
    for _ in 0..6 {
        env.step(&zeros);
        let v = env.state(0).base_lin_vel;
        speeds.push((v[0] * v[0] + v[1] * v[1]).sqrt());
    }
    // Without pushes the robot hardly moves in 0.1 s; a push changes velocity by up to 1.5 m/s.
    assert!(
        speeds.iter().cloned().fold(0.0, f32::max) > 0.2,
        "{speeds:?}"
    );
}

struct TwoTerms;
impl RewardFn for TwoTerms {
    fn term_names(&self) -> Vec<String> {
        vec!["alive".into(), "forward".into()]
    }
    fn evaluate(&self, s: &State, out: &mut [f32]) {
        out[0] = 2.0;
        out[1] = s.base_lin_vel[0];
    }
}

#[test]
fn rewards_are_terms_times_dt_and_episode_sums_add_up() {
    let mut env = quiet_env("h1", "[env]\nepisode_length_s = 0.2\n", "reward");
    env.set_reward(Some(Arc::new(TwoTerms)));
    assert_eq!(env.term_names(), ["alive", "forward"]);
    let zeros = vec![0.0; env.num_envs() * env.num_actions()];
    let mut total = vec![0.0f32; env.num_envs()];
    let mut forward = vec![0.0f32; env.num_envs()];
    for _ in 0..10 {
        let out = env.step(&zeros);
        let rewards = out.rewards.to_vec();
        let finished = out.finished.to_vec();
        for i in 0..env.num_envs() {
            total[i] += rewards[i];
        }
        if finished.is_empty() {
            for i in 0..env.num_envs() {
                let expected = 0.02 * (2.0 + env.state(i).base_lin_vel[0]);
                assert!(
                    (rewards[i] - expected).abs() < 1e-5,
                    "{} vs {expected}",
                    rewards[i]
                );
                forward[i] += 0.02 * env.state(i).base_lin_vel[0];
            }
        } else {
            for f in &finished {
                assert!(
                    (f.term_sums[0] - 0.02 * 2.0 * 10.0).abs() < 1e-4,
                    "alive sum {}",
                    f.term_sums[0]
                );
                assert!((f.total_reward - total[f.env]).abs() < 1e-4);
                assert!((f.term_sums[0] + f.term_sums[1] - f.total_reward).abs() < 1e-4);
            }
        }
    }
}

#[test]
fn observations_follow_the_legged_gym_layout_and_scales() {
    let mut env = quiet_env("pointfoot", "", "obs");
    let out = env.step(&[0.5; 4 * 6]);
    let obs = out.obs[..30].to_vec();
    let s = env.state(0).clone();
    for k in 0..3 {
        assert!((obs[k] - 2.0 * s.base_lin_vel[k]).abs() < 1e-5);
        assert!((obs[3 + k] - 0.25 * s.base_ang_vel[k]).abs() < 1e-5);
        assert!((obs[6 + k] - s.projected_gravity[k]).abs() < 1e-5);
    }
    assert!(
        (obs[9] - 2.0 * s.commands[0]).abs() < 1e-5
            && (obs[11] - 0.25 * s.commands[2]).abs() < 1e-5
    );
    for j in 0..6 {
        assert!((obs[12 + j] - (s.dof_pos[j] - s.default_dof_pos[j])).abs() < 1e-5);
        assert!((obs[18 + j] - 0.05 * s.dof_vel[j]).abs() < 1e-5);
        assert_eq!(obs[24 + j], 0.5);
    }
    assert_eq!(env.layout().policy[12], "dof_pos_abad_L_joint");
}

#[test]
fn noise_perturbs_only_the_policy_observation() {
    let mut noisy = quiet_env(
        "pointfoot",
        "[observations.noise]\nenabled = true\n",
        "noise",
    );
    let out = noisy.step(&[0.0; 24]);
    let (obs, privileged) = (out.obs[..30].to_vec(), out.privileged_obs[..30].to_vec());
    assert_ne!(obs, privileged, "noise on");
    // Commands and actions carry no noise.
    assert_eq!(obs[9..12], privileged[9..12]);
    let mut clean = quiet_env("pointfoot", "", "clean");
    let out = clean.step(&[0.0; 24]);
    assert_eq!(out.obs[..30], out.privileged_obs[..30]);
}

#[test]
fn domain_randomisation_draws_model_variants_within_ranges() {
    let env = quiet_env(
        "pointfoot",
        "[domain_rand]\nmodel_variants = 5\nfriction = { enabled = true, range = [0.6, 0.9] }\nadded_mass = { enabled = true, range = [1.0, 2.0] }\ncom_offset = { enabled = true, range = [-0.02, 0.02] }\n",
        "dr",
    );
    let v = env.variants();
    assert_eq!(v.len(), 5);
    let base = env.robot().total_mass;
    for x in v {
        assert!((0.6..=0.9).contains(&x.friction));
        assert!(
            (x.total_mass - base - x.added_mass).abs() < 1e-9
                && (1.0..=2.0).contains(&x.added_mass)
        );
        assert!(x.com_offset.iter().all(|c| c.abs() <= 0.02));
        let g = env.robot().ground_geom;
        assert_eq!(x.model.geom_friction()[g][0], x.friction);
    }
    assert!(v.windows(2).any(|w| w[0].friction != w[1].friction));
}

#[test]
fn feet_contacts_and_air_time_are_tracked() {
    let mut env = quiet_env("h1", "", "feet");
    let zeros = vec![0.0; env.num_envs() * env.num_actions()];
    for _ in 0..5 {
        env.step(&zeros);
    }
    let s = env.state(0);
    // Standing on both feet: both in contact, carrying about the robot's weight.
    assert!(s.feet_contact.iter().all(|c| *c), "{:?}", s.feet_contact);
    let fz: f32 = s.feet_contact_forces.iter().map(|f| f[2]).sum();
    let weight = env.robot().total_mass as f32 * 9.81;
    assert!(
        (fz - weight).abs() < 0.35 * weight,
        "feet carry {fz} N of {weight} N"
    );
    assert!(s.feet_air_time.iter().all(|t| *t == 0.0));
    assert!(s.feet_height.iter().all(|h| h.abs() < 0.1));
    assert!((s.base_height - 1.0).abs() < 0.1);
}

#[test]
fn diverging_physics_ends_the_episode_as_non_finite() {
    // Absurd gains and limits make the PD loop explode; MuJoCo resets the data itself, and the env
    // must notice and report it instead of carrying on from a silently reset state.
    let d = scratch("diverge");
    let src = repo().join("robots/pointfoot");
    let toml = std::fs::read_to_string(src.join("robot.toml")).unwrap();
    let toml = toml
        .replace("kp = 40.0", "kp = 1.0e12")
        .replace("torque_limits = 80.0", "torque_limits = 1.0e15")
        .replace(
            "model = \"pointfoot.xml\"",
            &format!("model = \"{}\"", src.join("pointfoot.xml").display()),
        );
    let toml = toml.replace(
        &format!("model = \"{}\"", src.join("pointfoot.xml").display()),
        "model = \"pointfoot.xml\"",
    );
    std::fs::write(d.join("robot.toml"), toml).unwrap();
    // Remove the model's own control clipping so that the torques really reach the joints.
    let xml = std::fs::read_to_string(src.join("pointfoot.xml")).unwrap();
    assert!(
        xml.contains("ctrllimited=\"true\""),
        "motors are clipped by ctrlrange in the model"
    );
    std::fs::write(
        d.join("pointfoot.xml"),
        xml.replace("ctrllimited=\"true\"", "ctrllimited=\"false\""),
    )
    .unwrap();
    let task = write_task_merged(&d, &d.join("robot.toml"), &[QUIET]);
    let (t, r) = TaskConfig::load(&task).unwrap();
    let mut env = LocomotionEnv::new(t, r).unwrap();
    let n = env.num_envs() * env.num_actions();
    let mut causes = Vec::new();
    for k in 0..20 {
        let a = if k % 2 == 0 { 100.0 } else { -100.0 };
        let out = env.step(&vec![a; n]);
        causes.extend(out.finished.iter().map(|f| f.cause.clone()));
    }
    assert!(causes.contains(&Termination::NonFinite), "{causes:?}");
}

#[test]
fn a_restored_snapshot_continues_bit_for_bit() {
    struct Alive;
    impl RewardFn for Alive {
        fn term_names(&self) -> Vec<String> {
            vec!["alive".into(), "air".into()]
        }
        fn evaluate(&self, s: &State, out: &mut [f32]) {
            out[0] = 1.0;
            out[1] = s.feet_last_air_time.iter().sum();
        }
    }
    let mut a = noisy_env(1, 5);
    a.set_reward(Some(Arc::new(Alive)));
    run(&mut a, 37, 1);
    let snap = a.snapshot();
    let states: Vec<State> = (0..a.num_envs()).map(|i| a.state(i).clone()).collect();
    let tail_a = run(&mut a, 40, 2);
    // Another env of the same task, driven elsewhere first, then restored.
    let mut b = noisy_env(1, 5);
    b.set_reward(Some(Arc::new(Alive)));
    run(&mut b, 11, 9);
    b.restore(&snap).expect("snapshot restores");
    for (i, s) in states.iter().enumerate() {
        assert_eq!(b.state(i), s, "state catalog of env {i} restored");
    }
    let tail_b = run(&mut b, 40, 2);
    assert_eq!(tail_a, tail_b);
    // A snapshot of another batch size is refused with a clear message.
    let mut c = quiet_env("pointfoot", "", "snap_other");
    let err = c.restore(&snap).unwrap_err().to_string();
    assert!(err.contains("envs"), "{err}");
}
