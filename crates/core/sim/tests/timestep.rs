//! The physics step follows the model file unless the task sets one (issue 21: Menagerie's Cassie
//! sets 0.5 ms and goes non-finite at the old fixed default of 5 ms), and every shipped task keeps
//! the step and policy rate it had.
mod common;
use anybipe_sim::TaskConfig;
use common::{repo, scratch, task, write_task};

#[test]
fn every_shipped_task_keeps_its_5_ms_step_and_50_hz_policy() {
    for name in [
        "pointfoot_flat",
        "pointfoot_rough",
        "h1_flat",
        "humanoid12_flat",
    ] {
        let (t, _) = TaskConfig::load(&task(name)).unwrap();
        assert_eq!(t.env.sim_dt, 0.005, "{name}");
        assert_eq!(t.env.decimation, 4, "{name}");
    }
}

/// A copy of the shipped point-foot robot whose model asks for a `timestep` of `dt`.
fn pointfoot_with_timestep(dir: &std::path::Path, dt: &str) -> std::path::PathBuf {
    let xml = std::fs::read_to_string(repo().join("robots/pointfoot/pointfoot.xml")).unwrap();
    assert!(xml.contains("timestep=\"0.005\""));
    std::fs::write(
        dir.join("pointfoot.xml"),
        xml.replace("timestep=\"0.005\"", &format!("timestep=\"{dt}\"")),
    )
    .unwrap();
    let robot = dir.join("robot.toml");
    std::fs::copy(repo().join("robots/pointfoot/robot.toml"), &robot).unwrap();
    robot
}

#[test]
fn a_task_without_sim_dt_takes_the_models_step_and_keeps_a_50_hz_policy() {
    let d = scratch("timestep_model");
    let robot = pointfoot_with_timestep(&d, "0.0005");
    let (t, r) = TaskConfig::load(&write_task(&d, &robot, "")).unwrap();
    assert_eq!(t.env.sim_dt, 0.0005);
    assert_eq!(t.env.decimation, 40);
    assert!((t.policy_dt() - 0.02).abs() < 1e-12);
    let env = anybipe_sim::LocomotionEnv::new(t, r).unwrap();
    assert_eq!(env.robot().model.opt().timestep, 0.0005);
    assert_eq!(env.robot().model_timestep, 0.0005);
}

#[test]
fn what_the_task_writes_wins_and_decimation_follows_a_written_step() {
    let d = scratch("timestep_written");
    let robot = pointfoot_with_timestep(&d, "0.0005");
    let (t, _) = TaskConfig::load(&write_task(&d, &robot, "[env]\nsim_dt = 0.002\n")).unwrap();
    assert_eq!((t.env.sim_dt, t.env.decimation), (0.002, 10));
    let (t, _) = TaskConfig::load(&write_task(
        &d,
        &robot,
        "[env]\nsim_dt = 0.005\ndecimation = 2\n",
    ))
    .unwrap();
    assert_eq!((t.env.sim_dt, t.env.decimation), (0.005, 2));
    let (t, _) = TaskConfig::load(&write_task(&d, &robot, "[env]\ndecimation = 8\n")).unwrap();
    assert_eq!((t.env.sim_dt, t.env.decimation), (0.0005, 8));
}

#[test]
fn the_derived_decimation_is_the_nearest_whole_number_of_steps() {
    use anybipe_sim::config::decimation_for;
    assert_eq!(decimation_for(0.005), 4);
    assert_eq!(decimation_for(0.002), 10);
    assert_eq!(decimation_for(0.003), 7);
    assert_eq!(decimation_for(0.05), 1);
}
