//! A compiled candidate inside the env, in a process that entered the sandbox (this test binary
//! holds this one test so that nothing else runs sandboxed): its rewards equal the same terms
//! written natively, bit for bit; a zero candidate gets exactly zero reward although the monitor
//! terms run beside it (no hidden survival bonus leaks in, unlike the public AnyBipe code); a
//! panicking term yields NaN (which the env zeroes) and a recorded failure instead of unwinding into the host.
use anybipe_candidates::compile::{StateLib, Toolchain, compile};
use anybipe_candidates::loaded::LoadedReward;
use anybipe_candidates::sandbox::{self, Policy};
use anybipe_candidates::validate::validate;
use anybipe_rewards::FnTerms;
use anybipe_sim::{LocomotionEnv, TaskConfig};
use anybipe_state::{RewardFn, State};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const CANDIDATE: &str = "use anybipe_state::State;
pub fn height(s: &State) -> f32 {
    2.0 * s.base_height
}
pub fn action_rate(s: &State) -> f32 {
    -0.01 * s.actions.iter().zip(&s.last_actions).map(|(a, b)| (a - b) * (a - b)).sum::<f32>()
}
pub fn stepped(s: &State) -> f32 {
    if s.feet_first_contact.iter().any(|&c| c) { 1.0 } else { 0.0 }
}
";
const ZERO: &str = "use anybipe_state::State;
pub fn nothing(_s: &State) -> f32 { 0.0 }
pub fn still_nothing(s: &State) -> f32 { 0.0 * s.base_height }
";
const PANICS: &str = "use anybipe_state::State;
pub fn fine(s: &State) -> f32 { s.base_height }
pub fn bad(s: &State) -> f32 { s.dof_pos[1000] }
";

fn native() -> FnTerms {
    fn height(s: &State) -> f32 {
        2.0 * s.base_height
    }
    fn action_rate(s: &State) -> f32 {
        -0.01
            * s.actions
                .iter()
                .zip(&s.last_actions)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f32>()
    }
    fn stepped(s: &State) -> f32 {
        if s.feet_first_contact.iter().any(|&c| c) {
            1.0
        } else {
            0.0
        }
    }
    FnTerms::new(&[
        ("height", height),
        ("action_rate", action_rate),
        ("stepped", stepped),
    ])
}

fn build(tc: &Toolchain, lib: &StateLib, dir: &Path, src: &str) -> PathBuf {
    let v = validate(src, &anybipe_rewards::monitor::is_reserved).unwrap();
    let out = compile(tc, lib, dir, src, &v.terms).unwrap();
    out.library
        .unwrap_or_else(|| panic!("{}", out.summary.text))
}

fn env(repo: &Path) -> LocomotionEnv {
    let (mut task, robot) = TaskConfig::load(&repo.join("tasks/pointfoot_flat.toml")).unwrap();
    task.env.num_envs = 4;
    task.env.threads = 1;
    let mut env = LocomotionEnv::new(task, robot).unwrap();
    env.set_monitor(Some(Arc::new(anybipe_rewards::monitor::terms())));
    env
}

/// Steps with deterministic varying actions; returns every reward and the monitor sums of finished episodes.
fn roll(env: &mut LocomotionEnv, steps: usize) -> (Vec<f32>, f32) {
    let mut rewards = Vec::new();
    let mut survival = 0.0;
    let na = env.num_envs() * env.num_actions();
    for t in 0..steps {
        let actions: Vec<f32> = (0..na)
            .map(|k| ((t * 7 + k * 3) as f32 * 0.37).sin())
            .collect();
        let out = env.step(&actions);
        rewards.extend_from_slice(out.rewards);
        survival += out.finished.iter().map(|f| f.monitor_sums[0]).sum::<f32>();
    }
    (rewards, survival)
}

#[test]
fn compiled_candidate_in_a_sandboxed_env() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..");
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("loaded-in-env");
    let _ = std::fs::remove_dir_all(&root);
    let tc = Toolchain::find().unwrap();
    let lib = StateLib::prepare(&tc, &root.join("state-lib")).unwrap();
    let paths = [CANDIDATE, ZERO, PANICS]
        .iter()
        .enumerate()
        .map(|(i, src)| build(&tc, &lib, &root.join(format!("c{i}")), src))
        .collect::<Vec<_>>();
    let proof = sandbox::enter(&Policy {
        writable: vec![root.clone()],
        readable: vec![repo.join("tasks"), repo.join("robots")],
        cpu_seconds: 120,
        address_space: 8 << 30,
        max_file_size: 1 << 30,
        require_single_thread: false,
    })
    .unwrap();

    let compiled = LoadedReward::open(&paths[0], &proof).unwrap();
    assert_eq!(compiled.term_names(), ["height", "action_rate", "stepped"]);
    let mut a = env(&repo);
    a.set_reward(Some(Arc::new(compiled)));
    let mut b = env(&repo);
    b.set_reward(Some(Arc::new(native())));
    let (ra, _) = roll(&mut a, 200);
    let (rb, _) = roll(&mut b, 200);
    assert!(ra.iter().any(|&r| r != 0.0));
    assert_eq!(
        ra, rb,
        "the compiled candidate must reward exactly like the same terms written natively"
    );

    let mut z = env(&repo);
    z.set_reward(Some(Arc::new(
        LoadedReward::open(&paths[1], &proof).unwrap(),
    )));
    let (rz, survival) = roll(&mut z, 400);
    assert!(
        survival > 0.0,
        "the monitor terms ran and episodes finished"
    );
    assert!(
        rz.iter().all(|&r| r == 0.0),
        "a zero candidate must get exactly zero reward"
    );

    let bad = Arc::new(LoadedReward::open(&paths[2], &proof).unwrap());
    let mut p = env(&repo);
    p.set_reward(Some(bad.clone()));
    assert!(p.reward_failure().is_none());
    let (rp, _) = roll(&mut p, 1);
    assert!(
        rp.iter().all(|r| r.is_finite()),
        "the env never passes NaN on"
    );
    let failure = p.reward_failure().expect("the panic is recorded");
    assert!(
        failure.contains("term `bad` panicked") && failure.contains("candidate.rs:3"),
        "{failure}"
    );
    let mut out = [0.0f32; 2];
    bad.evaluate(&State::sized(6, 2, 0), &mut out);
    assert_eq!(out[0], 0.0);
    assert!(out[1].is_nan(), "a panicked term reads NaN");
}
