"""The point-foot flat-ground task of anybipe, as a vectorised rsl_rl `VecEnv` over MuJoCo's Python bindings.

It replicates `tasks/pointfoot_flat.toml` as anybipe runs it (crates/core/sim/src/env/slot.rs and obs.rs,
rewards/pointfoot.rs): the same MJCF plus a ground plane, 0.005 s physics, decimation 4, PD every physics
step (Kp 40, Kd 1.5, clipped to 80 N m) around the default pose with action scale 0.5, legged_gym's
observation order, scales and uniform noise, a 39-entry critic observation, commands resampled every
10 s in heading mode, pushes every 7 s, terminations on tilt > 1 rad and base contact, time-out after
20 s, 8 randomised model variants (friction, added base mass, base COM offset) and the 19 reward terms
of rewards/pointfoot.rs, vectorised with numpy.

The PD law runs inside MuJoCo: each motor is turned into a position servo (gain Kp, bias -Kp q - Kd qd,
forcerange +-80), which is exactly `clip(Kp (target - q) - Kd qd, -80, 80)` evaluated at every physics
step with the explicit Euler integrator the model uses. Everything the reward needs beyond qpos/qvel
(foot positions and velocities, net contact forces per body, actuator torques) comes from MuJoCo
sensors, so a batch can be stepped either
  - "rollout": `mujoco.rollout.Rollout(nthread=T)`, MuJoCo's multithreaded C++ batch stepper, or
  - "loop": one `MjData` per env, `mujoco.mj_step(model, data, nstep=decimation)` in a Python loop.
"""
from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from time import perf_counter

import mujoco
import mujoco.rollout
import numpy as np
import torch
from tensordict import TensorDict

try:
    from rsl_rl.env import VecEnv
except ImportError:  # let the env be imported (and tested) without rsl_rl
    VecEnv = object

REPO = Path(__file__).resolve().parents[2]

# Task constants (tasks/pointfoot_flat.toml and the task-file defaults in crates/core/sim/src/config/task.rs).
SIM_DT = 0.005
DECIMATION = 4
DT = SIM_DT * DECIMATION
EPISODE_S = 20.0
RESAMPLE_S = 10.0
PUSH_S = 7.0
PUSH_VEL = 1.0
LIN_VEL_X = (-1.0, 1.0)
LIN_VEL_Y = (-0.5, 0.5)
ANG_VEL_YAW = (-1.0, 1.0)
HEADING = (-math.pi, math.pi)
STANDING_SHARE = 0.1
ZERO_THRESHOLD = 0.2
MAX_TILT = 1.0
CONTACT_THRESHOLD = 1.0
CLIP_ACTIONS = 100.0
CLIP_OBS = 100.0
# init_state defaults
DOF_POS_NOISE = 0.1
BASE_XY_NOISE = 1.0
BASE_VEL_NOISE = 0.5
SPAWN_CLEARANCE = 0.01
# domain_rand
MODEL_VARIANTS = 8
FRICTION = (0.5, 1.25)
ADDED_MASS = (-1.0, 2.0)
COM_OFFSET = (-0.02, 0.02)
# observation scales and noise (legged_gym)
S_LIN, S_ANG, S_DOFPOS, S_DOFVEL, S_CONTACT = 2.0, 0.25, 1.0, 0.05, 0.01
N_LIN, N_ANG, N_GRAV, N_DOFPOS, N_DOFVEL = 0.1, 0.2, 0.05, 0.01, 1.5
# rewards/pointfoot.rs
TRACKING_SIGMA = 0.25
AIR_TIME_MIN, AIR_TIME_MAX = 0.25, 0.65
MIN_FEET_DISTANCE = 0.1
SOFT_TORQUE_LIMIT = 0.8
MAX_CONTACT_FORCE = 100.0

TERM_NAMES = [
    "tracking_lin_vel", "tracking_ang_vel", "survival", "feet_air_time", "no_fly", "unbalance_feet_air_time",
    "unbalance_feet_height", "feet_distance", "collision", "base_height", "orientation", "stand_still",
    "torque_limits", "torques", "dof_acc", "action_rate", "lin_vel_z", "ang_vel_xy", "feet_contact_forces",
]


def load_robot(robot_toml: Path) -> dict:
    with open(robot_toml, "rb") as f:
        r = tomllib.load(f)
    n = len(r["joints"])
    expand = lambda v: np.full(n, float(v)) if np.isscalar(v) else np.asarray(v, dtype=np.float64)
    r["default_pose"] = expand(r["default_pose"])
    for k in ("kp", "kd", "torque_limits", "velocity_limits"):
        r[k] = expand(r[k])
    r["model_path"] = (robot_toml.parent / r["model"]).resolve()
    return r


def build_spec(robot: dict) -> mujoco.MjSpec:
    """The robot's MJCF plus a ground plane, sensors for what the reward reads, PD motors as servos."""
    xml = Path(robot["model_path"]).read_text()
    # anybipe adds the ground as a plane with default contype/conaffinity and friction (1, 0.005, 0.0001).
    xml = xml.replace("<worldbody>", '<worldbody>\n    <geom name="ground" type="plane" size="0 0 0.05"/>', 1)
    contact_bodies = list(robot["feet"]) + list(robot["terminate_contacts"]) + list(robot["penalize_contacts"])
    sensors = []
    for b in robot["feet"]:
        sensors.append(f'<framepos name="pos_{b}" objtype="xbody" objname="{b}"/>')
        sensors.append(f'<framelinvel name="vel_{b}" objtype="xbody" objname="{b}"/>')
    for b in contact_bodies:
        # Net force of all contacts of the body; MuJoCo reports the force the body exerts (sign flipped below).
        sensors.append(f'<contact name="cf_{b}" body1="{b}" data="force" reduce="netforce" num="1"/>')
    for j in robot["joints"]:
        sensors.append(f'<actuatorfrc name="tau_{j}" actuator="{j}"/>')
    xml = xml.replace("</sensor>", "  " + "\n    ".join(sensors) + "\n  </sensor>", 1)
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.timestep = SIM_DT
    by_name = {a.name: a for a in spec.actuators}
    for i, j in enumerate(robot["joints"]):
        a = by_name[j]
        kp, kd, lim = robot["kp"][i], robot["kd"][i], robot["torque_limits"][i]
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.gainprm[:] = 0.0
        a.gainprm[0] = kp
        a.biasprm[:] = 0.0
        a.biasprm[1] = -kp
        a.biasprm[2] = -kd
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-lim, lim]
    return spec


def quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates world vectors v (N,3) into the frames of quaternions q (N,4, w first)."""
    w = q[:, :1]
    u = q[:, 1:]
    return v * (2.0 * w * w - 1.0) - 2.0 * w * np.cross(u, v) + 2.0 * u * np.sum(u * v, axis=1, keepdims=True)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    w = q[:, :1]
    u = q[:, 1:]
    return v * (2.0 * w * w - 1.0) + 2.0 * w * np.cross(u, v) + 2.0 * u * np.sum(u * v, axis=1, keepdims=True)


def wrap_angle(a):
    return np.mod(a + math.pi, 2.0 * math.pi) - math.pi


class PointFootEnv(VecEnv):
    """256 point-foot bipeds on flat ground, rsl_rl 5.x `VecEnv` interface."""

    def __init__(self, num_envs: int = 256, stepping: str = "rollout", threads: int = 2, seed: int = 1,
                 robot_toml: Path | None = None, device: str = "cpu"):
        self.num_envs = num_envs
        self.device = device
        self.stepping = stepping
        self.physics_s = 0.0  # wall seconds inside the MuJoCo stepping calls, for compare.py's floor
        self.threads = threads
        self.rng = np.random.default_rng(seed)
        self.robot = robot = load_robot(robot_toml or REPO / "robots/pointfoot/robot.toml")
        self.cfg = {"task": "pointfoot_flat", "num_envs": num_envs, "stepping": stepping, "threads": threads}
        spec = build_spec(robot)
        base_model = spec.compile()
        self.nj = nj = len(robot["joints"])
        self.num_actions = nj
        self.max_episode_length = int(round(EPISODE_S / DT))
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)

        m = base_model
        jids = [m.joint(j).id for j in robot["joints"]]
        self.qpos_adr = np.array([m.jnt_qposadr[j] for j in jids])
        self.dof_adr = np.array([m.jnt_dofadr[j] for j in jids])
        self.jnt_range = np.array([m.jnt_range[j] for j in jids])
        self.base_id = m.body(robot["base_body"]).id
        self.q0 = robot["default_pose"]
        self.kp, self.kd, self.tau_lim = robot["kp"], robot["kd"], robot["torque_limits"]
        self.action_scale = float(robot.get("action_scale", 0.5))
        self.nominal_height = float(robot["nominal_base_height"])
        sadr = lambda name: (m.sensor(name).adr[0], m.sensor(name).dim[0])
        self.s_feet_pos = [sadr(f"pos_{b}") for b in robot["feet"]]
        self.s_feet_vel = [sadr(f"vel_{b}") for b in robot["feet"]]
        self.s_feet_cf = [sadr(f"cf_{b}") for b in robot["feet"]]
        self.s_term_cf = [sadr(f"cf_{b}") for b in robot["terminate_contacts"]]
        self.s_pen_cf = [sadr(f"cf_{b}") for b in robot["penalize_contacts"]]
        self.s_tau = sadr(f"tau_{robot['joints'][0]}")[0]
        assert all(sadr(f"tau_{j}")[0] == self.s_tau + i for i, j in enumerate(robot["joints"]))

        # Randomised model variants (anybipe's make_variants): friction of every geom, added base mass
        # (inertia scaled alike), base COM offset, then mj_setConst.
        self.models, self.var_friction, self.var_added_mass = [], [], []
        base_mass = m.body_mass[self.base_id]
        for _ in range(MODEL_VARIANTS):
            mv = spec.compile()
            fr = self.rng.uniform(*FRICTION)
            added = self.rng.uniform(*ADDED_MASS)
            com = self.rng.uniform(*COM_OFFSET, size=3)
            mv.geom_friction[:, 0] = fr
            new_mass = max(base_mass + added, 0.1 * base_mass)
            mv.body_mass[self.base_id] = new_mass
            mv.body_inertia[self.base_id] *= new_mass / base_mass
            mv.body_ipos[self.base_id] += com
            mujoco.mj_setConst(mv, mujoco.MjData(mv))
            # anybipe skips island discovery on a one-tree model (`model::skip_unused_physics`: the
            # trajectory stays bit for bit the same); so does this env, to run the same physics work.
            # Sensors stay on here: this env reads its state from them.
            if mv.ntree <= 1:
                mv.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND
            self.models.append(mv)
            self.var_friction.append(fr)
            self.var_added_mass.append(added)
        self.var_friction = np.array(self.var_friction)
        self.var_added_mass = np.array(self.var_added_mass)
        self.nq, self.nv, self.ns = m.nq, m.nv, m.nsensordata

        n = num_envs
        self.variant = np.zeros(n, dtype=np.int64)
        self.qpos = np.zeros((n, self.nq))
        self.qvel = np.zeros((n, self.nv))
        self.sens = np.zeros((n, self.ns))
        self.time = np.zeros(n)
        if stepping == "rollout":
            spec_full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
            self.nstate = mujoco.mj_stateSize(m, spec_full)
            self.t_off = 0
            self.qpos_off = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME.value)
            self.qvel_off = self.qpos_off + self.nq
            self.state = np.zeros((n, self.nstate))
            self.out_state = np.zeros((n, DECIMATION, self.nstate))
            self.out_sens = np.zeros((n, DECIMATION, self.ns))
            self.ctrl = np.zeros((n, DECIMATION, nj))
            self.roll = mujoco.rollout.Rollout(nthread=threads)
            self.roll_datas = [mujoco.MjData(m) for _ in range(max(threads, 1))]
            self.scratch = [mujoco.MjData(mv) for mv in self.models]
            self.model_list = [self.models[0]] * n
        elif stepping == "loop":
            self.datas = [mujoco.MjData(self.models[0]) for _ in range(n)]
        else:
            raise ValueError(f"stepping must be rollout or loop, not {stepping}")

        # Per-env bookkeeping (anybipe's State catalog, the parts the task and reward read).
        nf, npen = len(robot["feet"]), len(robot["penalize_contacts"])
        z = lambda *s: np.zeros((n,) + s)
        self.episode_step = np.zeros(n, dtype=np.int64)
        self.commands = z(4)
        self.actions, self.last_actions, self.last_last_actions = z(nj), z(nj), z(nj)
        self.targets = z(nj)
        self.dof_pos, self.dof_vel, self.last_dof_vel, self.dof_acc, self.torques = z(nj), z(nj), z(nj), z(nj), z(nj)
        self.base_pos, self.base_quat = z(3), z(4)
        self.base_lin_vel, self.base_ang_vel, self.last_base_lin_vel, self.proj_grav = z(3), z(3), z(3), z(3)
        self.yaw, self.base_height = z(), z()
        self.feet_pos, self.feet_vel, self.feet_cf = z(nf, 3), z(nf, 3), z(nf, 3)
        self.feet_height = z(nf)
        self.feet_contact = np.zeros((n, nf), dtype=bool)
        self.last_contacts = np.zeros((n, nf), dtype=bool)
        self.feet_first_contact = np.zeros((n, nf), dtype=bool)
        self.feet_air_time, self.feet_last_air_time = z(nf), z(nf)
        self.feet_last_swing_height, self.feet_contact_time, self.swing_peak = z(nf), z(nf), z(nf)
        self.body_contact = np.zeros((n, npen), dtype=bool)
        self.body_cf_norm = z(npen)
        self.term_cf_norm = z(len(robot["terminate_contacts"]))
        self.episode_sums = z(len(TERM_NAMES))
        self.episode_reward = z()
        self.obs = np.zeros((n, 30), dtype=np.float32)
        self.privileged = np.zeros((n, 39), dtype=np.float32)
        self.noise_amp = np.concatenate([
            np.full(3, N_LIN * S_LIN), np.full(3, N_ANG * S_ANG), np.full(3, N_GRAV), np.zeros(3),
            np.full(nj, N_DOFPOS * S_DOFPOS), np.full(nj, N_DOFVEL * S_DOFVEL), np.zeros(nj)])
        self.resample_every = max(int(round(RESAMPLE_S / DT)), 1)
        self.push_every = max(int(round(PUSH_S / DT)), 1)

        self.reset_envs(np.arange(n))
        self.observe()

    # ----------------------------------------------------------------------------------------------- rsl_rl API
    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": torch.from_numpy(self.obs.copy()), "critic": torch.from_numpy(self.privileged.copy())},
                          batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -CLIP_ACTIONS, CLIP_ACTIONS)
        self.actions[:] = a
        self.targets[:] = self.q0 + self.action_scale * a
        finite = self.physics()
        done, time_out = self.post_physics(finite)
        self.episode_length_buf = torch.from_numpy(self.episode_step.copy())
        obs = self.get_observations()
        extras = {"time_outs": torch.from_numpy(time_out)}
        if self.finished_log:
            extras["log"] = self.finished_log
        return obs, torch.from_numpy(self.reward.astype(np.float32)), torch.from_numpy(done), extras

    # ----------------------------------------------------------------------------------------------- physics
    def physics(self) -> np.ndarray:
        """`decimation` physics steps of every env with the PD targets held; returns which stayed valid."""
        t0 = self.time.copy()
        wall0 = perf_counter()
        if self.stepping == "rollout":
            self.ctrl[:] = self.targets[:, None, :]
            self.roll.rollout(self.model_list, self.roll_datas, self.state, self.ctrl, nstep=DECIMATION,
                              state=self.out_state, sensordata=self.out_sens, skip_checks=True,
                              control_spec=mujoco.mjtState.mjSTATE_CTRL.value, initial_warmstart=None,
                              chunk_size=None)
            self.state[:] = self.out_state[:, -1]
            self.sens[:] = self.out_sens[:, -1]
            self.time[:] = self.state[:, self.t_off]
            self.qpos[:] = self.state[:, self.qpos_off:self.qpos_off + self.nq]
            self.qvel[:] = self.state[:, self.qvel_off:self.qvel_off + self.nv]
        else:
            models, variant, targets = self.models, self.variant, self.targets
            qpos, qvel, sens, time = self.qpos, self.qvel, self.sens, self.time
            step = mujoco.mj_step
            for i, d in enumerate(self.datas):
                d.ctrl[:] = targets[i]
                step(models[variant[i]], d, DECIMATION)
                qpos[i] = d.qpos
                qvel[i] = d.qvel
                sens[i] = d.sensordata
                time[i] = d.time
        self.physics_s += perf_counter() - wall0
        # MuJoCo resets a diverged simulation (its clock rewinds): such a step is not valid.
        return (np.abs(self.time - (t0 + DECIMATION * SIM_DT)) < 0.5 * SIM_DT) & np.isfinite(self.qpos).all(axis=1)

    def set_qpos_qvel(self, i: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Resets env i's MuJoCo state to (qpos, qvel) at time 0 and runs a forward pass into self.* rows."""
        m = self.models[self.variant[i]]
        if self.stepping == "rollout":
            d = self.scratch[self.variant[i]]
            self.model_list[i] = m
        else:
            d = self.datas[i]
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        self.qpos[i] = d.qpos
        self.qvel[i] = d.qvel
        self.sens[i] = d.sensordata
        self.time[i] = 0.0
        if self.stepping == "rollout":
            mujoco.mj_getState(m, d, self.state[i], mujoco.mjtState.mjSTATE_FULLPHYSICS.value)

    # ----------------------------------------------------------------------------------------------- task logic
    def read_state(self, idx=None) -> None:
        """Fills the state catalog from qpos, qvel and sensordata (slot.rs read_state), for envs idx."""
        s = slice(None) if idx is None else idx
        qpos, qvel, sens = self.qpos[s], self.qvel[s], self.sens[s]
        pos, quat = qpos[:, 0:3], qpos[:, 3:7]
        self.base_pos[s] = pos
        self.base_quat[s] = quat
        w, x, y, zq = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
        self.yaw[s] = np.arctan2(2.0 * (w * zq + x * y), 1.0 - 2.0 * (y * y + zq * zq))
        self.base_lin_vel[s] = quat_rotate_inverse(quat, qvel[:, 0:3])
        self.base_ang_vel[s] = qvel[:, 3:6]
        grav = np.zeros_like(pos)
        grav[:, 2] = -1.0
        self.proj_grav[s] = quat_rotate_inverse(quat, grav)
        self.base_height[s] = pos[:, 2]
        self.dof_pos[s] = qpos[:, self.qpos_adr]
        self.dof_vel[s] = qvel[:, self.dof_adr]
        self.dof_acc[s] = (self.dof_vel[s] - self.last_dof_vel[s]) / DT
        self.torques[s] = sens[:, self.s_tau:self.s_tau + self.nj]
        for k, (a, _) in enumerate(self.s_feet_pos):
            self.feet_pos[s, k] = sens[:, a:a + 3]
        for k, (a, _) in enumerate(self.s_feet_vel):
            self.feet_vel[s, k] = sens[:, a:a + 3]
        for k, (a, _) in enumerate(self.s_feet_cf):
            self.feet_cf[s, k] = -sens[:, a:a + 3]
        for k, (a, _) in enumerate(self.s_pen_cf):
            self.body_cf_norm[s, k] = np.linalg.norm(sens[:, a:a + 3], axis=1)
        for k, (a, _) in enumerate(self.s_term_cf):
            self.term_cf_norm[s, k] = np.linalg.norm(sens[:, a:a + 3], axis=1)
        self.body_contact[s] = self.body_cf_norm[s] > CONTACT_THRESHOLD
        self.feet_height[s] = self.feet_pos[s, :, 2]
        # Feet contacts, filtered over two steps as legged_gym does, air time and swing height.
        contact = self.feet_cf[s, :, 2] > CONTACT_THRESHOLD
        filtered = contact | self.last_contacts[s]
        self.last_contacts[s] = contact
        air = self.feet_air_time[s]
        first = filtered & (air > 0.0)
        self.feet_first_contact[s] = first
        self.feet_contact[s] = contact
        self.feet_last_air_time[s] = np.where(first, air + DT, self.feet_last_air_time[s])
        self.feet_last_swing_height[s] = np.where(first, self.swing_peak[s], self.feet_last_swing_height[s])
        self.swing_peak[s] = np.where(filtered, 0.0, np.maximum(self.swing_peak[s], self.feet_height[s]))
        self.feet_air_time[s] = np.where(filtered, 0.0, air + DT)
        self.feet_contact_time[s] = np.where(filtered, self.feet_contact_time[s] + DT, 0.0)

    def resample_commands(self, idx: np.ndarray) -> None:
        k = len(idx)
        if k == 0:
            return
        r = self.rng
        cmd = np.stack([r.uniform(*LIN_VEL_X, k), r.uniform(*LIN_VEL_Y, k), r.uniform(*ANG_VEL_YAW, k),
                        r.uniform(*HEADING, k)], axis=1)
        small = np.hypot(cmd[:, 0], cmd[:, 1]) < ZERO_THRESHOLD
        cmd[small, :2] = 0.0
        stand = r.random(k) < STANDING_SHARE
        cmd[stand, :3] = 0.0
        cmd[stand, 3] = self.yaw[idx][stand]
        self.commands[idx] = cmd
        self.update_heading(idx)

    def update_heading(self, idx=None) -> None:
        s = slice(None) if idx is None else idx
        self.commands[s, 2] = np.clip(0.5 * wrap_angle(self.commands[s, 3] - self.yaw[s]), *ANG_VEL_YAW)

    def post_physics(self, finite: np.ndarray):
        self.episode_step += 1
        self.read_state()
        self.resample_commands(np.nonzero(self.episode_step % self.resample_every == 0)[0])
        self.update_heading()
        push = np.nonzero(self.episode_step % self.push_every == 0)[0]
        if len(push):
            v = self.rng.uniform(-PUSH_VEL, PUSH_VEL, size=(len(push), 2))
            self.qvel[push, 0:2] = v
            if self.stepping == "rollout":
                self.state[push, self.qvel_off:self.qvel_off + 2] = v
            else:
                for i, vi in zip(push, v):
                    self.datas[i].qvel[0:2] = vi
        # Terminations.
        base_contact = (self.term_cf_norm > CONTACT_THRESHOLD).any(axis=1)
        tilt = np.arccos(np.clip(-self.proj_grav[:, 2], -1.0, 1.0))
        time_out = self.episode_step * DT >= EPISODE_S - 1e-6
        failed = ~finite | base_contact | (tilt > MAX_TILT)
        done = failed | time_out
        time_out &= ~failed
        # Rewards.
        terms = self.reward_terms()
        terms[~np.isfinite(terms)] = 0.0
        self.episode_sums += terms * DT
        self.reward = terms.sum(axis=1) * DT
        self.episode_reward += self.reward
        self.finished_log = None
        ended = np.nonzero(done)[0]
        if len(ended):
            self.finished_log = {"/episode_reward": float(self.episode_reward[ended].mean()),
                                 "/episode_length": float(self.episode_step[ended].mean())}
            self.reset_envs(ended)
        self.observe()
        self.last_last_actions[:] = self.last_actions
        self.last_actions[:] = self.actions
        self.last_dof_vel[:] = self.dof_vel
        self.last_base_lin_vel[:] = self.base_lin_vel
        return done, time_out

    def reward_terms(self) -> np.ndarray:
        """The 19 terms of rewards/pointfoot.rs for every env, scales inside, (N, 19)."""
        c = self.commands
        lv, av = self.base_lin_vel, self.base_ang_vel
        moving = (np.hypot(c[:, 0], c[:, 1]) > 0.1) | (np.abs(c[:, 2]) > 0.1)
        t = np.empty((self.num_envs, len(TERM_NAMES)))
        ex, ey = c[:, 0] - lv[:, 0], c[:, 1] - lv[:, 1]
        t[:, 0] = 10.0 * np.exp(-(ex * ex + ey * ey) / TRACKING_SIGMA)
        e = c[:, 2] - av[:, 2]
        t[:, 1] = 5.0 * np.exp(-(e * e) / TRACKING_SIGMA)
        t[:, 2] = 100.0
        la = self.feet_last_air_time
        step_err = np.minimum(la - AIR_TIME_MIN, 0.0) + np.minimum(AIR_TIME_MAX - la, 0.0)
        t[:, 3] = np.where(moving, 60.0 * np.sum(np.where(self.feet_first_contact, step_err, 0.0), axis=1), 0.0)
        t[:, 4] = (self.feet_contact.sum(axis=1) == 1).astype(np.float64)
        t[:, 5] = -300.0 * np.var(la, axis=1)
        t[:, 6] = -60.0 * np.var(self.feet_last_swing_height, axis=1)
        fp = self.feet_pos
        d = np.hypot(fp[:, 0, 0] - fp[:, 1, 0], fp[:, 0, 1] - fp[:, 1, 1])
        t[:, 7] = -100.0 * np.clip(MIN_FEET_DISTANCE - d, 0.0, 1.0)
        t[:, 8] = -50.0 * self.body_contact.sum(axis=1)
        h = self.base_height - self.nominal_height
        t[:, 9] = -10.0 * h * h
        g = self.proj_grav
        t[:, 10] = -5.0 * (g[:, 0] ** 2 + g[:, 1] ** 2)
        t[:, 11] = np.where(moving, 0.0, -np.abs(self.dof_pos - self.q0).sum(axis=1))
        t[:, 12] = -0.1 * np.maximum(np.abs(self.torques) - SOFT_TORQUE_LIMIT * self.tau_lim, 0.0).sum(axis=1)
        t[:, 13] = -2.5e-5 * (self.torques ** 2).sum(axis=1)
        t[:, 14] = -2.5e-7 * (self.dof_acc ** 2).sum(axis=1)
        t[:, 15] = -0.01 * ((self.actions - self.last_actions) ** 2).sum(axis=1)
        t[:, 16] = -0.5 * lv[:, 2] ** 2
        t[:, 17] = -0.05 * (av[:, 0] ** 2 + av[:, 1] ** 2)
        excess = np.maximum(np.linalg.norm(self.feet_cf, axis=2) - MAX_CONTACT_FORCE, 0.0)
        t[:, 18] = -0.01 * excess.sum(axis=1)
        return t

    def reset_envs(self, idx: np.ndarray) -> None:
        """slot.rs reset for envs idx: new model variant, randomised initial state, fresh buffers and commands."""
        k = len(idx)
        r = self.rng
        self.variant[idx] = r.integers(0, MODEL_VARIANTS, size=k)
        x = r.uniform(-BASE_XY_NOISE, BASE_XY_NOISE, k)
        y = r.uniform(-BASE_XY_NOISE, BASE_XY_NOISE, k)
        yaw = r.uniform(-math.pi, math.pi, k)
        quat = np.stack([np.cos(0.5 * yaw), np.zeros(k), np.zeros(k), np.sin(0.5 * yaw)], axis=1)
        lin = r.uniform(-BASE_VEL_NOISE, BASE_VEL_NOISE, (k, 3))
        ang = r.uniform(-BASE_VEL_NOISE, BASE_VEL_NOISE, (k, 3))
        dq = r.uniform(-DOF_POS_NOISE, DOF_POS_NOISE, (k, self.nj))
        qpos = np.zeros((k, self.nq))
        qvel = np.zeros((k, self.nv))
        qpos[:, 0], qpos[:, 1], qpos[:, 2] = x, y, self.nominal_height + SPAWN_CLEARANCE
        qpos[:, 3:7] = quat
        qpos[:, self.qpos_adr] = np.clip(self.q0 + dq, self.jnt_range[:, 0], self.jnt_range[:, 1])
        qvel[:, 0:3] = quat_rotate(quat, lin)
        qvel[:, 3:6] = ang
        for j, i in enumerate(idx):
            self.set_qpos_qvel(i, qpos[j], qvel[j])
        self.episode_sums[idx] = 0.0
        self.episode_reward[idx] = 0.0
        self.last_contacts[idx] = False
        self.swing_peak[idx] = 0.0
        self.episode_step[idx] = 0
        self.actions[idx] = 0.0
        for buf in (self.feet_air_time, self.feet_last_air_time, self.feet_last_swing_height, self.feet_contact_time):
            buf[idx] = 0.0
        self.feet_first_contact[idx] = False
        self.read_state(idx)
        self.last_actions[idx] = 0.0
        self.last_last_actions[idx] = 0.0
        self.last_dof_vel[idx] = self.dof_vel[idx]
        self.dof_acc[idx] = 0.0
        self.last_base_lin_vel[idx] = self.base_lin_vel[idx]
        self.torques[idx] = 0.0
        self.resample_commands(idx)

    def observe(self) -> None:
        """Privileged (critic, 39) and policy (30, noisy) observations, obs.rs / slot.rs observe."""
        c = self.commands
        p = np.concatenate([
            self.base_lin_vel * S_LIN, self.base_ang_vel * S_ANG, self.proj_grav,
            c[:, 0:1] * S_LIN, c[:, 1:2] * S_LIN, c[:, 2:3] * S_ANG,
            (self.dof_pos - self.q0) * S_DOFPOS, self.dof_vel * S_DOFVEL, self.actions,
            self.feet_cf.reshape(self.num_envs, -1) * S_CONTACT,
            self.var_friction[self.variant][:, None], self.var_added_mass[self.variant][:, None],
            np.ones((self.num_envs, 1)),  # motor strength (not randomised in this task)
        ], axis=1)
        np.clip(p, -CLIP_OBS, CLIP_OBS, out=p)
        self.privileged[:] = p
        noise = self.rng.uniform(-1.0, 1.0, (self.num_envs, 30)) * self.noise_amp
        self.obs[:] = np.clip(p[:, :30] + noise, -CLIP_OBS, CLIP_OBS)
