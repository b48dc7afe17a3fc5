"""What MuJoCo's own options cost on the point-foot robot, and which leave the trajectory unchanged.

    /tmp/rslrl-venv/bin/python bench/rsl_rl/physics_options.py [--rounds 15]

Steps 64 copies of `robots/pointfoot/pointfoot.xml` on a ground plane with `mujoco.rollout` (one
thread) from the "stand" keyframe for 100 physics steps of small random torques, once with the model
as written and once per option, the variants interleaved round by round. Prints, per option, the
largest difference in the final states against the model as written (0 means the option is exact
here) and the per-`mj_step` time against it (minimum and median over rounds). The throughput
benchmark needs this to know which savings are free (exact: anybipe takes them, see
`model::skip_unused_physics`) and which would change the physics of both stacks.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

REPO = Path(__file__).resolve().parents[2]


def model(xml: str, flags: int = 0, **opt) -> mujoco.MjModel:
    m = mujoco.MjModel.from_xml_string(xml)
    m.opt.disableflags |= flags
    for k, v in opt.items():
        setattr(m.opt, k, v)
    return m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    xml = (REPO / "robots/pointfoot/pointfoot.xml").read_text()
    xml = xml.replace("<worldbody>", '<worldbody>\n<geom name="floor" type="plane" size="0 0 1"/>', 1)
    D = mujoco.mjtDisableBit
    variants = {
        "as written": model(xml),
        "sensors off": model(xml, D.mjDSBL_SENSOR),
        "islands off": model(xml, D.mjDSBL_ISLAND),
        "sensors + islands off": model(xml, D.mjDSBL_SENSOR | D.mjDSBL_ISLAND),
        "eulerdamp off": model(xml, D.mjDSBL_EULERDAMP),
        "midphase off": model(xml, D.mjDSBL_MIDPHASE),
        "implicitfast": model(xml, integrator=mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
        "elliptic cones": model(xml, cone=mujoco.mjtCone.mjCONE_ELLIPTIC),
        "CG solver": model(xml, solver=mujoco.mjtSolver.mjSOL_CG),
        "Newton, 10 iterations": model(xml, iterations=10, ls_iterations=10),
    }
    m0 = variants["as written"]
    d0 = mujoco.MjData(m0)
    mujoco.mj_resetDataKeyframe(m0, d0, 0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.zeros(mujoco.mj_stateSize(m0, spec))
    mujoco.mj_getState(m0, d0, s0, spec)
    n, T = args.envs, args.steps
    ctrl = np.clip(np.random.default_rng(0).normal(0, 2, size=(n, T, m0.nu)), -80, 80)
    init = np.tile(s0, (n, 1))
    roll = mujoco.rollout.Rollout(nthread=1)
    ref, _ = roll.rollout([m0] * n, [mujoco.MjData(m0)], init, ctrl)
    diffs, times = {}, {k: [] for k in variants}
    for r in range(args.rounds):
        for k, m in variants.items():
            t = time.perf_counter()
            st, _ = roll.rollout([m] * n, [mujoco.MjData(m)], init, ctrl)
            times[k].append((time.perf_counter() - t) / (n * T) * 1e6)
            diffs.setdefault(k, float(np.abs(st - ref).max()))
    base_min, base_med = min(times["as written"]), float(np.median(times["as written"]))
    print(f"{n} envs x {T} physics steps, {args.rounds} interleaved rounds, mujoco {mujoco.__version__}")
    print(f"{'option':<24} {'max |state diff|':>16} {'min us/step':>11} {'vs as written':>13} "
          f"{'median us':>9} {'vs as written':>13}")
    for k, v in times.items():
        print(f"{k:<24} {diffs[k]:>16.3e} {min(v):>11.2f} {min(v) / base_min:>13.3f} "
              f"{np.median(v):>9.2f} {np.median(v) / base_med:>13.3f}")


if __name__ == "__main__":
    main()
