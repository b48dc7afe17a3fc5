#!/usr/bin/env python3
"""A stand-in Unitree robot for anybipe's tests, on Unitree's own Python SDK (unitree_sdk2py over
CycloneDDS) and MuJoCo's Python bindings: it simulates a shipped robot file's model hanging in its
gantry (the base held still, the joints free), publishes `rt/lowstate` with the CRC the SDK
computes, and applies `rt/lowcmd` through each motor's PD (tau = kp (q - q_m) + kd (dq - dq_m) +
tau_ff, clamped to the actuator's range), rejecting a command whose CRC is wrong as the robot does.
At the end (its duration, or SIGTERM) it writes what it saw as JSON (--status)."""
import argparse
import json
import pathlib
import signal
import threading
import time
import tomllib

import mujoco
import numpy as np
import unitree_sdk2py.core.channel as channel

# Loopback discovery: give CycloneDDS a participant index and the local peer, so that a DDS
# stack that sends its discovery by unicast on `lo` (which has no MULTICAST flag) is found.
channel.ChannelConfigHasInterface = channel.ChannelConfigHasInterface.replace(
    "</General>",
    "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    '<Peers><Peer Address="127.0.0.1"/></Peers></Discovery>',
)
from unitree_sdk2py.core.channel import (  # noqa: E402
    ChannelFactoryInitialize,
    ChannelPublisher,
    ChannelSubscriber,
)
from unitree_sdk2py.utils.crc import CRC  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", required=True, help="robot file (robot.toml) with a [unitree] table")
    ap.add_argument("--domain", type=int, default=1)
    ap.add_argument("--interface", default="lo")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to run")
    ap.add_argument("--silent-after", type=float, default=None,
                    help="stop publishing the state after this many seconds (the link went silent)")
    ap.add_argument("--start-offset", type=float, default=0.0,
                    help="start every joint this far (rad) from 0 towards the middle of its range")
    ap.add_argument("--status", default=None, help="write what was seen here (JSON) at the end")
    a = ap.parse_args()

    robot_file = pathlib.Path(a.robot)
    robot = tomllib.loads(robot_file.read_text())
    table = robot["unitree"]
    family = table["family"]
    motors = table["motors"]
    model = mujoco.MjModel.from_xml_path(str(robot_file.parent / robot["model"]))
    data = mujoco.MjData(model)
    joints = robot["joints"]
    qadr = [model.jnt_qposadr[model.joint(j).id] for j in joints]
    vadr = [model.jnt_dofadr[model.joint(j).id] for j in joints]
    act = [model.actuator(j).id for j in joints]
    ranges = [model.jnt_range[model.joint(j).id] for j in joints]
    for k, j in enumerate(joints):
        lo, hi = ranges[k]
        mid = 0.5 * (lo + hi)
        data.qpos[qadr[k]] = np.copysign(a.start_offset, mid) if a.start_offset else 0.0
    base = data.qpos[:7].copy()
    base[2] = max(base[2], 1.5)
    data.qpos[:7] = base
    mujoco.mj_forward(model, data)

    if family == "go":
        from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowState_ as new_state
        from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_, LowState_
    else:
        from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowState_ as new_state
        from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_

    ChannelFactoryInitialize(a.domain, a.interface)
    crc = CRC()
    lock = threading.Lock()
    latest = {"cmd": None}
    seen = {"accepted": 0, "rejected": 0, "max_kp": 0.0, "last_kp": [], "last_q": [], "modes": []}

    def on_cmd(msg):
        if crc.Crc(msg) != msg.crc:
            seen["rejected"] += 1
            return
        with lock:
            latest["cmd"] = msg
            seen["accepted"] += 1

    sub = ChannelSubscriber("rt/lowcmd", LowCmd_)
    sub.Init(on_cmd, 10)
    pub = ChannelPublisher("rt/lowstate", LowState_)
    pub.Init()

    state = new_state()
    if family == "hg":
        state.mode_machine = 5
    dt = model.opt.timestep
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    start = time.monotonic()
    tick = 0
    while time.monotonic() - start < a.duration and not stop.is_set():
        step_start = time.monotonic()
        with lock:
            cmd = latest["cmd"]
        for k, j in enumerate(joints):
            tau = 0.0
            if cmd is not None:
                m = cmd.motor_cmd[motors[j]]
                if m.mode != 0:
                    q, dq = data.qpos[qadr[k]], data.qvel[vadr[k]]
                    tau = m.kp * (m.q - q) + m.kd * (m.dq - dq) + m.tau
            lo, hi = model.actuator_ctrlrange[act[k]]
            data.ctrl[act[k]] = min(max(tau, lo), hi)
        mujoco.mj_step(model, data)
        # The gantry: the base stays where it hangs.
        data.qpos[:7] = base
        data.qvel[:6] = 0.0
        if cmd is not None:
            kps = [cmd.motor_cmd[motors[j]].kp for j in joints]
            seen["max_kp"] = max(seen["max_kp"], max(kps))
            seen["last_kp"] = kps
            seen["last_q"] = [cmd.motor_cmd[motors[j]].q for j in joints]
            seen["modes"] = [cmd.motor_cmd[motors[j]].mode for j in joints]
            if family == "hg":
                seen["mode_machine"] = cmd.mode_machine
        silent = a.silent_after is not None and time.monotonic() - start > a.silent_after
        if not silent:
            tick += 1
            state.tick = tick
            state.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
            state.imu_state.gyroscope = [0.0, 0.0, 0.0]
            state.imu_state.accelerometer = [0.0, 0.0, 9.81]
            for k, j in enumerate(joints):
                ms = state.motor_state[motors[j]]
                ms.q = float(data.qpos[qadr[k]])
                ms.dq = float(data.qvel[vadr[k]])
                ms.tau_est = float(data.ctrl[act[k]])
            state.crc = crc.Crc(state)
            pub.Write(state)
        left = dt - (time.monotonic() - step_start)
        if left > 0:
            time.sleep(left)
    seen["ticks"] = tick
    if a.status:
        pathlib.Path(a.status).write_text(json.dumps(seen))


if __name__ == "__main__":
    main()
