"""Env-steps/s of anybipe against rsl_rl + PyTorch + MuJoCo's Python bindings, on the same task.

    /tmp/rslrl-venv/bin/python bench/rsl_rl/compare.py --iterations 30 --network both [--pairs 5]

For each network it trains rsl_rl's OnPolicyRunner on pointfoot_env.PointFootEnv for one warm-up iteration
and then N timed ones, then runs `target/release/anybipe train` for N iterations with the same settings,
and prints env-steps/s (collection + learning), median collection and learning seconds per iteration and
the ratio ours / rsl_rl. See README.md beside this file.
"""
from __future__ import annotations

import argparse
import contextlib
import glob
import io
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(HERE))
sys.dont_write_bytecode = True  # keep bench/rsl_rl free of __pycache__

NETWORKS = {"default": [128, 128], "large": [512, 256, 128]}
NUM_ENVS = 256
STEPS_PER_ENV = 24


def busy_processes() -> list[str]:
    """Other processes that would take cores from the timings: an `anybipe train`, a cargo build."""
    found = []
    for args in (["-f", "anybipe train"], ["-x", "cargo"], ["-x", "rustc"]):
        r = subprocess.run(["pgrep", "-a", *args], capture_output=True, text=True)
        for line in r.stdout.splitlines():
            pid, _, cmd = line.partition(" ")
            if int(pid) != os.getpid():
                found.append(f"{pid} {cmd[:60]}")
    return found


def wait_for_idle_cpu(max_minutes: float) -> None:
    """Waits while another `anybipe train` or a cargo build runs: it would take both cores."""
    deadline = time.time() + max_minutes * 60
    while True:
        busy = busy_processes()
        if not busy:
            return
        if time.time() > deadline:
            sys.exit(f"still busy after {max_minutes} min ({'; '.join(busy)}); not timing")
        print(f"waiting for: {'; '.join(busy)}", flush=True)
        time.sleep(30)


def load_avg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def rsl_rl_cfg(hidden: list[int]) -> dict:
    """rsl_rl 5.x runner config: its PPO defaults, written out, with the task's network."""
    return {
        "num_steps_per_env": STEPS_PER_ENV,
        "save_interval": 100,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": 5,
            "num_mini_batches": 4,
            "clip_param": 0.2,
            "gamma": 0.99,
            "lam": 0.95,
            "value_loss_coef": 1.0,
            "entropy_coef": 0.005,  # as tasks/pointfoot_flat.toml sets it
            "learning_rate": 1.0e-3,
            "max_grad_norm": 1.0,
            "use_clipped_value_loss": True,
            "schedule": "adaptive",
            "desired_kl": 0.01,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(hidden),
            "activation": "elu",
            "obs_normalization": True,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0},
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(hidden),
            "activation": "elu",
            "obs_normalization": True,
        },
        "logger": "tensorboard",
    }


def probe_stepping(threads: int) -> dict[str, float]:
    """Seconds per policy step of the two stepping methods, env only (random actions, 48 steps)."""
    import torch
    from pointfoot_env import PointFootEnv

    out = {}
    for method in ("rollout", "loop"):
        env = PointFootEnv(num_envs=NUM_ENVS, stepping=method, threads=threads, seed=7)
        g = torch.Generator().manual_seed(0)
        for _ in range(4):
            env.step(torch.randn(NUM_ENVS, 6, generator=g) * 0.3)
        times = []
        for _ in range(48):
            a = torch.randn(NUM_ENVS, 6, generator=g) * 0.3
            t = time.perf_counter()
            env.step(a)
            times.append(time.perf_counter() - t)
        out[method] = statistics.median(times)
    return out


def run_rsl_rl(hidden: list[int], iterations: int, stepping: str, threads: int, seed: int) -> dict:
    import torch
    from rsl_rl.runners import OnPolicyRunner
    from pointfoot_env import PointFootEnv

    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    env = PointFootEnv(num_envs=NUM_ENVS, stepping=stepping, threads=threads, seed=seed)
    log_dir = tempfile.mkdtemp(prefix="rslrl-bench-")
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(env, rsl_rl_cfg(hidden), log_dir=log_dir, device="cpu")
    times: list[tuple[float, float]] = []
    physics: list[float] = []  # wall seconds of each iteration inside the MuJoCo stepping calls
    physics_mark = [0.0]
    original_log = runner.logger.log

    def log(**kw):
        times.append((kw["collect_time"], kw["learn_time"]))
        physics.append(env.physics_s - physics_mark[0])
        physics_mark[0] = env.physics_s
        with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints a 30-line block per iteration
            original_log(**kw)
        n = len(times)
        if n % 10 == 0:
            c, l = times[-1]
            lg = runner.logger
            mean = lambda q: sum(q) / len(q) if q else float("nan")
            print(f"  rsl_rl it {n:4d}  {NUM_ENVS * STEPS_PER_ENV / (c + l):7.0f} steps/s  collection {c:.3f} s  "
                  f"learning {l:.3f} s  reward {mean(lg.rewbuffer):8.3f}  ep len {mean(lg.lenbuffer):6.1f}", flush=True)

    runner.logger.log = log
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(1)  # warm-up: first-call allocations, thread pools, the logging writer
    times.clear()
    physics.clear()
    runner.learn(iterations)
    coll = [c for c, _ in times]
    learn = [l for _, l in times]
    total_steps = NUM_ENVS * STEPS_PER_ENV * len(times)
    return {
        "steps_per_s": total_steps / (sum(coll) + sum(learn)),
        "collection_s": statistics.median(coll),
        "learning_s": statistics.median(learn),
        "physics_s": statistics.median(physics),
        "median_steps_per_s": statistics.median(NUM_ENVS * STEPS_PER_ENV / (c + l) for c, l in times),
        "iterations": len(times),
    }


def task_file(hidden: list[int], tmp: Path) -> Path:
    """A copy of tasks/pointfoot_flat.toml with the network set and the robot path made absolute."""
    src = REPO / "tasks/pointfoot_flat.toml"
    text = src.read_text()
    robot = (src.parent / re.search(r'^robot\s*=\s*"([^"]+)"', text, re.M).group(1)).resolve()
    text = re.sub(r'^robot\s*=.*$', f'robot = "{robot}"', text, count=1, flags=re.M)
    dims = "[" + ", ".join(str(h) for h in hidden) + "]"
    text, n1 = re.subn(r"^actor_hidden_dims\s*=.*$", f"actor_hidden_dims = {dims}", text, flags=re.M)
    text, n2 = re.subn(r"^critic_hidden_dims\s*=.*$", f"critic_hidden_dims = {dims}", text, flags=re.M)
    if n1 != 1 or n2 != 1:
        sys.exit(f"{src}: expected one actor_hidden_dims and one critic_hidden_dims line in [train.policy]")
    out = tmp / f"pointfoot_flat_{'x'.join(map(str, hidden))}.toml"
    out.write_text(text)
    return out


def run_ours(hidden: list[int], iterations: int, threads: int, binary: Path, tmp: Path, pair: int) -> dict:
    task = task_file(hidden, tmp)
    out_dir = tmp / f"ours_{'x'.join(map(str, hidden))}_{pair}"
    cmd = [str(binary), "train", "--task", str(task), "--out", str(out_dir), "--iterations", str(iterations),
           "--envs", str(NUM_ENVS), "--threads", str(threads)]
    print("  $ " + " ".join(cmd), flush=True)
    p = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    for line in p.stdout.splitlines():
        if line.startswith("it ") or line.startswith("trained") or line.startswith("cost split"):
            print("  " + line, flush=True)
    if p.returncode != 0:
        sys.exit(f"anybipe train failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    m = re.search(r"trained (\d+) iterations \((\d+) env steps in total\) in ([0-9.]+) s", p.stdout)
    if not m:
        sys.exit(f"no 'trained ... in X s' line in the output of anybipe train:\n{p.stdout}")
    its, steps, secs = int(m.group(1)), int(m.group(2)), float(m.group(3))
    res = {"steps_per_s": steps / secs, "iterations": its, "collection_s": float("nan"),
           "learning_s": float("nan"), "physics_s": float("nan"), "median_steps_per_s": float("nan")}
    # Per-iteration times from the run's TensorBoard events (Perf/collection time, Perf/learning_time).
    events = sorted(glob.glob(str(out_dir / "events.out.tfevents.*")))
    if events:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        ea = EventAccumulator(events[-1], size_guidance={"scalars": 0})
        ea.Reload()
        tags = ea.Tags()["scalars"]
        if "Perf/collection time" in tags and "Perf/learning_time" in tags:
            coll = [e.value for e in ea.Scalars("Perf/collection time")]
            learn = [e.value for e in ea.Scalars("Perf/learning_time")]
            res["collection_s"] = statistics.median(coll)
            res["learning_s"] = statistics.median(learn)
            res["median_steps_per_s"] = statistics.median(
                NUM_ENVS * STEPS_PER_ENV / (c + l) for c, l in zip(coll, learn))
        if "Perf/physics_time" in tags:
            # CPU seconds inside mj_step summed over the env threads; / threads is the wall time the
            # physics takes when the threads share it perfectly.
            res["physics_s"] = statistics.median(e.value for e in ea.Scalars("Perf/physics_time")) / threads
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=30, help="timed iterations per stack and network")
    ap.add_argument("--network", choices=["default", "large", "both"], default="both",
                    help="default: [128, 128] (the task's), large: [512, 256, 128] (rsl_rl's)")
    ap.add_argument("--stepping", choices=["rollout", "loop", "auto"], default="auto",
                    help="Python-side stepping: mujoco.rollout (threaded) or a Python loop over MjData; "
                         "auto times both first and takes the faster")
    ap.add_argument("--threads", type=int, default=2, help="threads for torch, mujoco.rollout and anybipe")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--pairs", type=int, default=1,
                    help="runs of each stack per network, rsl_rl and anybipe alternating; with more than one "
                         "the summary gives the median and range of the pairs' ratios (this VM drifts by "
                         "about 20 %% from one minute to the next, so a single pair can land anywhere in it)")
    ap.add_argument("--binary", type=Path, default=REPO / "target/release/anybipe")
    ap.add_argument("--wait-minutes", type=float, default=40.0,
                    help="wait this long for another `anybipe train` to finish before timing")
    args = ap.parse_args()
    if not args.binary.exists():
        sys.exit(f"{args.binary} not found: build it with `cargo build --release` first")

    import mujoco
    import rsl_rl  # noqa: F401
    import torch
    from importlib.metadata import version

    wait_for_idle_cpu(args.wait_minutes)
    print(f"date {time.strftime('%Y-%m-%d %H:%M:%S %Z')}  cpus {os.cpu_count()}  load {load_avg()}")
    print(f"python {sys.version.split()[0]}  torch {torch.__version__}  rsl-rl-lib {version('rsl-rl-lib')}  "
          f"mujoco {mujoco.__version__}  numpy {version('numpy')}  torch threads {args.threads}")

    stepping = args.stepping
    if stepping == "auto":
        probe = probe_stepping(args.threads)
        stepping = min(probe, key=probe.get)
        print("Python stepping probe (env only, median s per policy step of 256 envs): "
              + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in probe.items()) + f" -> {stepping}")
    desc = {"rollout": f"mujoco.rollout.Rollout(nthread={args.threads}), PD as position servos",
            "loop": "Python loop over MjData, mj_step(nstep=4), PD as position servos"}[stepping]
    print(f"Python stepping: {desc}")

    nets = ["default", "large"] if args.network == "both" else [args.network]
    tmp = Path(tempfile.mkdtemp(prefix="anybipe-bench-"))
    rows = []
    for net in nets:
        hidden = NETWORKS[net]
        for pair in range(args.pairs):
            print(f"\n== network {net} {hidden}, pair {pair + 1}/{args.pairs}: rsl_rl, 1 warm-up + "
                  f"{args.iterations} iterations", flush=True)
            r = run_rsl_rl(hidden, args.iterations, stepping, args.threads, args.seed)
            print(f"== network {net} {hidden}, pair {pair + 1}/{args.pairs}: anybipe, {args.iterations} iterations",
                  flush=True)
            o = run_ours(hidden, args.iterations, args.threads, args.binary, tmp, pair)
            rows.append((net, hidden, r, o))

    print(f"\nload after: {load_avg()}")
    print(f"\n{NUM_ENVS} envs x {STEPS_PER_ENV} steps per iteration, {args.iterations} timed iterations; "
          "env-steps/s = all env steps / (collection + learning time); s/it are medians")
    hdr = (f"{'stack':<28} {'network':<16} {'env-steps/s':>11} {'median it':>10} {'collect s/it':>12} "
           f"{'physics s/it':>12} {'learn s/it':>10} {'ours/rsl_rl':>11}")
    print(hdr)
    print("-" * len(hdr))
    for net, hidden, r, o in rows:
        name = "x".join(map(str, hidden))
        print(f"{'rsl_rl+torch (' + stepping + ')':<28} {name:<16} {r['steps_per_s']:>11.0f} {r['median_steps_per_s']:>10.0f} "
              f"{r['collection_s']:>12.3f} {r['physics_s']:>12.3f} {r['learning_s']:>10.3f} {'':>11}")
        print(f"{'anybipe':<28} {name:<16} {o['steps_per_s']:>11.0f} {o['median_steps_per_s']:>10.0f} "
              f"{o['collection_s']:>12.3f} {o['physics_s']:>12.3f} {o['learning_s']:>10.3f} "
              f"{o['steps_per_s'] / r['steps_per_s']:>10.2f}x")
    print("('median it' = median over iterations of 6144 / (collection + learning) of one iteration;")
    print(" 'physics s/it': rsl_rl's wall time in the mujoco.rollout / mj_step calls, anybipe's CPU time in")
    print(" mj_step / threads)")
    print("\nBound set by the physics both stacks share: rsl_rl's median s/it over anybipe's physics s/it,")
    print("and over anybipe's physics + learning s/it (what anybipe would reach with zero env overhead):")
    for net, hidden, r, o in rows:
        rsl_it = NUM_ENVS * STEPS_PER_ENV / r["median_steps_per_s"]
        print(f"  {'x'.join(map(str, hidden)):<16} physics only {rsl_it / o['physics_s']:5.2f}x   "
              f"physics + learning {rsl_it / (o['physics_s'] + o['learning_s']):5.2f}x")
    if args.pairs > 1:
        print(f"\nOver the {args.pairs} pairs of each network (medians; ratios are per pair):")
        for net in nets:
            mine = [(r, o) for n, _, r, o in rows if n == net]
            ratios = sorted(o["steps_per_s"] / r["steps_per_s"] for r, o in mine)
            bounds = [NUM_ENVS * STEPS_PER_ENV / r["median_steps_per_s"] / (o["physics_s"] + o["learning_s"])
                      for r, o in mine]
            print(f"  {'x'.join(map(str, NETWORKS[net])):<16} rsl_rl {statistics.median(r['steps_per_s'] for r, _ in mine):7.0f}"
                  f"  anybipe {statistics.median(o['steps_per_s'] for _, o in mine):7.0f} env-steps/s"
                  f"  ratio median {statistics.median(ratios):.2f}x (range {ratios[0]:.2f}-{ratios[-1]:.2f})"
                  f"  bound physics + learning {statistics.median(bounds):.2f}x")


if __name__ == "__main__":
    main()
