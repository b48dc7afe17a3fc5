//! PPO update benchmark: one full `Ppo::update` (5 epochs x 4 minibatches, rsl_rl's defaults) on a
//! synthetic rollout of the point-foot task's sizes (256 envs x 24 steps, 27 policy and 39 critic
//! observations, 6 actions, [128, 128] ELU actor and critic), at one thread and at the pool's
//! thread count, in interleaved rounds. Prints the median seconds per update and the ratio.
//!
//! At 2+ threads the loss runs the actor and the critic side by side, one thread each. Measured on
//! the 2-core machine (2026-12-13, 5 rounds each): [128, 128] 1.63x of one thread, where letting
//! `gemm` thread each product gave 0.91x (slower than one thread: a minibatch's products are
//! too small to share); [512, 256, 128] 1.61x against 1.14x.
//! gemm's AVX-512 kernels (feature `x86-v4`) against its AVX2 ones, the two builds
//! run alternately (6 and 4 runs of 3 rounds, medians of the 2-thread line): [128, 128] 83 against
//! 115 ms per update, [512, 256, 128] 680 against 1000 ms.
//!
//! Run: `cargo bench -p anybipe-train --bench ppo_update [rounds] [hidden]` (`hidden` like 512,256,128).
use anybipe_rng::Rng;
use anybipe_train::config::AlgorithmConfig;
use anybipe_train::nn::{Activation, Par};
use anybipe_train::ppo::{ActorCritic, Ppo, Rollout, normal};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    v[v.len() / 2]
}

fn rollout(rng: &mut Rng, ac: &ActorCritic, envs: usize, steps: usize) -> Rollout {
    let (no, nc, na) = (27, 39, 6);
    let mut r = Rollout::new(envs, steps, no, nc, na, false);
    let n = envs * steps;
    for x in r.obs.iter_mut().chain(r.critic_obs.iter_mut()) {
        *x = normal(rng);
    }
    let sigma: Vec<f32> = ac.log_std().iter().map(|l| l.exp()).collect();
    r.sigma.clone_from(&sigma);
    for i in 0..n {
        for k in 0..na {
            r.mu[i * na + k] = 0.1 * normal(rng);
            r.actions[i * na + k] = r.mu[i * na + k] + sigma[k] * normal(rng);
        }
        r.log_prob[i] = -3.0 + 0.1 * normal(rng);
        r.values[i] = normal(rng);
        r.rewards[i] = normal(rng);
        r.dones[i] = rng.unit() < 0.01;
    }
    let last = vec![0.0f32; envs];
    r.compute_returns(&last, 0.99, 0.95, true);
    r
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let rounds: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(9);
    let hidden: Vec<usize> = args
        .get(1)
        .map(|h| {
            h.split(',')
                .map(|x| x.parse().expect("hidden sizes"))
                .collect()
        })
        .unwrap_or_else(|| vec![128, 128]);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    // Inside the pool, as the trainer runs its update (the calling thread is then a pool thread).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| run(rounds, &hidden, threads));
}

fn run(rounds: usize, hidden: &[usize], threads: usize) {
    let mut rng = Rng::new(1, 0);
    let ac0 = ActorCritic::new(27, 39, 6, hidden, hidden, Activation::Elu, 1.0, &mut rng);
    let r = rollout(&mut rng, &ac0, 256, 24);
    let cfg = AlgorithmConfig::default();
    println!(
        "PPO update, {} samples, {} epochs x {} minibatches, hidden {hidden:?}; median of {rounds} rounds",
        r.len(),
        cfg.num_learning_epochs,
        cfg.num_mini_batches
    );
    let modes = [("1 thread", Par::Seq), ("pool", Par::Threads(threads))];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); modes.len()];
    for round in 0..=rounds {
        for (m, (_, par)) in modes.iter().enumerate() {
            let mut ac = ac0.clone();
            let mut ppo = Ppo::new(cfg.clone(), ac.params.len());
            let mut rng = Rng::new(7, 0);
            let t = Instant::now();
            let stats = ppo.update(&mut ac, &r, 0.0, &mut rng, *par);
            let s = t.elapsed().as_secs_f64();
            assert!(stats.surrogate.is_finite());
            if round > 0 {
                times[m].push(s);
            }
        }
    }
    let base = median(times[0].clone());
    for ((name, _), t) in modes.iter().zip(times) {
        let t = median(t);
        println!(
            "{name:<10} ({threads} in pool) {:8.1} ms per update  {:5.2}x of 1 thread",
            t * 1e3,
            base / t
        );
    }
}
