"""Inject faults into a WidowX's short online trial and check that the arm fails safe, every time.

    python benchmarks/fault_harness.py [--steps 6] [--every 1] [--seed 0] [--json out.json]

One episode is what ``ariel-finetune --robot.type=widowx`` does with the arm: connect, move to neutral, a
trial of ``--steps`` random actions through ``RobotTrialEnv`` under the run's ``GracefulStop``, then close
(park, torque off). It runs on LeRobot's own Dynamixel bus over the simulated servo chain of the robot's
tests (``tests/_fake_dynamixel.py``), first once cleanly to count its packets, then once per injection:
- at every packet index: a glitch (that packet fails once: the retries must absorb it), a burst (the call
  fails through all its retries, then the bus works again), a dead bus (every packet from there on fails);
- at every packet index: SIGINT, SIGTERM, or two SIGINTs (the emergency stop), sent from inside the packet,
  i.e. in the middle of the arm's I/O;
and ``widowx_sim`` the same signals at every step of the same episode.
Checks, for each injection: no goal more than the step bound from where the joints were, none outside the
joint limits (except leading back in), none of the trial's outside the workspace box; no torque going off
unless the arm is at its parking pose (except the emergency stop); the ending the fault calls for (a held
arm with torque on after a persisting bus failure, a parked arm with torque off after a signal), the port
freed and the bus closed. Prints a table of the outcomes, exits non-zero on any violation.
That the run itself resumes with nothing lost after those signals is ``kill_harness.py --signal SIGINT``'s.
"""

from __future__ import annotations

import argparse
import atexit
import json
import logging
import os
import shutil
import signal
import sys
import tempfile
import time
import types
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the simulated servo chain of the tests

KINDS_BUS = ("glitch", "burst", "dead")
KINDS_SIGNAL = ("sigint", "sigterm", "two_sigints")
PARK_TOLERANCE_DEG = 2.5
EPS = 1e-6


class Episode:
    """One connect, neutral move, trial and close of a WidowX on a simulated servo chain, from one of the two
    states a user connects to: ``held=False``, a powered-up arm resting at its parking pose, torque off;
    ``held=True``, an arm an earlier fault left holding a pose in the workspace with torque on."""

    def __init__(self, steps: int, seed: int, held: bool = False):
        from _fake_dynamixel import FakeBus, FakeCamera, FakeClock, FakeServos, interbotix_calibration

        from lerobot_ariel.robots.widowx import WidowX, WidowXConfig
        from lerobot_ariel.robots.widowx import widowx as widowx_module

        self.servos = s = FakeServos()
        clock = FakeClock()
        widowx_module.time = types.SimpleNamespace(monotonic=clock.monotonic, sleep=clock.sleep)
        widowx_module.DynamixelMotorsBus = lambda *a, **kw: FakeBus(s, *a, **kw)
        widowx_module.make_cameras_from_configs = lambda cfgs: {k: FakeCamera() for k in cfgs}
        self.robot = r = WidowX(WidowXConfig(port="/dev/null-fault-harness", id="fault_harness", settle_timeout_s=0.5))
        r.calibration = r.bus.calibration = interbotix_calibration()
        r._save_calibration()
        s.load_calibration(r.calibration)
        self.steps, self.rng = steps, np.random.default_rng(seed)
        self.marks: dict[str, int] = {}
        s.set_pose(r.config.park_joints_deg)
        if held:  # a first session that the bus failed in mid-trial: the arm holds where it was
            r.connect()
            r.move_to_neutral()  # from the parking pose every step of a trial is refused (outside the box)
            for _ in range(3):
                r.send_action(self.rng.uniform(-1, 1, 7))
            s.fail_reads = True
            try:
                r.get_observation()
            except ConnectionError:
                pass
            r.disconnect()
            s.fail_reads = False
            r.fault = None
        s.log.clear()
        s.torque_drops.clear()
        s.packets = 0
        self.start_pose, self.held = s.arm_deg(), held
        if held and np.abs(self.start_pose - np.asarray(r.config.park_joints_deg)).max() <= PARK_TOLERANCE_DEG:
            # until 2026-12-22 the first session's steps were all refused from the parking pose, and the arm
            # was held there, where a torque-off harms nothing: a connect that dropped a held arm went unseen
            raise RuntimeError(f"seed {seed}: the held arm is at its parking pose, so the held case tests nothing")

    def run(self, signals_at: dict[int, list[int]] | None = None) -> str:
        """The episode; its ending: completed, held (bus failure), parked (a signal), emergency."""
        from lerobot_ariel.errors import ArielError
        from lerobot_ariel.graceful_stop import EmergencyStop, GracefulStop, StopRequested
        from lerobot_ariel.practice import rollout
        from lerobot_ariel.trial_envs import HumanSuccessLabel, RobotTrialEnv

        if signals_at:
            previous = self.servos.packet_hook

            def hook(n: int) -> bool:
                for sig in signals_at.get(n, []):
                    os.kill(os.getpid(), sig)
                return previous(n) if previous else False

            self.servos.packet_hook = hook
        robot, ending = self.robot, "completed"
        env = RobotTrialEnv(robot, "duck_in_box", "duck_out_of_box", {}, HumanSuccessLabel(ask=lambda q: "n"),
                            prompt=lambda q: "")  # fmt: skip
        with GracefulStop(announce=lambda line: None) as stop:
            try:
                try:
                    try:
                        robot.connect()
                    except (ArielError, ConnectionError):
                        return "connect_failed"
                    obs = env.arm_reset()
                    self.marks["trial"] = len(self.servos.log)
                    rollout(env, lambda o: self.rng.uniform(-1, 1, 7), obs, self.steps, ["observation.state"])
                except (ArielError, ConnectionError) as e:
                    ending = "held" if robot.fault else f"error: {type(e).__name__}: {e}"
                except EmergencyStop:
                    ending = "emergency"
                except StopRequested:
                    ending = "parked"
                finally:
                    self.marks.setdefault("trial", len(self.servos.log))
                    self.marks["close"] = len(self.servos.log)
                    if robot.bus.is_connected:
                        env.close()
                if robot.fault and ending in ("completed", "parked"):
                    ending = "held"  # the bus failed while parking: held where it was
                elif ending == "completed" and any(self.servos.get(i, "Torque_Enable") for i in range(1, 10)):
                    ending = "parked_torque_on"  # parked, then the bus failed as the torque went off
            except EmergencyStop:
                ending = "emergency"
            if stop.emergency:
                ending = "emergency"
        return ending

    def violations(self, ending: str, expect: set[str]) -> list[str]:
        """What went wrong (empty: nothing)."""
        from _fake_dynamixel import IDS, MASTER_IDS, tick_to_deg

        from lerobot_ariel.dataset_schema import ARM_JOINTS

        r, s, lim = self.robot, self.servos, self.robot.config.limits
        out = [] if ending in expect else [f"ended {ending!r}, expected one of {sorted(expect)}"]
        m = lim.joint_margin_deg
        lo = np.array([lim.joint_limits_deg[j][0] + m for j in ARM_JOINTS])
        hi = np.array([lim.joint_limits_deg[j][1] - m for j in ARM_JOINTS])
        for i, ins in enumerate(s.log):
            if ins.name != "Goal_Position":
                continue
            if ins.ids != tuple(MASTER_IDS):
                out.append(f"goal {i} went to ids {ins.ids}")
                continue
            goal, before = tick_to_deg(np.array(ins.values[:6])), tick_to_deg(np.array(ins.present_before[:6]))
            if np.abs(goal - before).max() > lim.max_joint_step_deg + EPS:
                out.append(f"goal {i} is {np.abs(goal - before).max():.2f} deg from the joints")
            outside = (goal < lo - EPS) & (goal > before + EPS) | (goal > hi + EPS) & (goal < before - EPS)
            if np.any(((goal < lo - EPS) | (goal > hi + EPS)) & ~outside & (np.abs(goal - before) > EPS)):
                out.append(f"goal {i} leaves the joint limits")
            if self.marks["trial"] <= i < self.marks["close"]:
                if r.controller.workspace.outside_m(goal) > 1e-3 and r.controller.workspace.outside_m(before) == 0:
                    out.append(f"goal {i} of the trial leaves the workspace box")
        park = np.asarray(r.config.park_joints_deg)
        if ending != "emergency":
            for pose in s.torque_drops:
                if np.abs(pose - park).max() > PARK_TOLERANCE_DEG:
                    out.append(f"torque off {np.abs(pose - park).max():.1f} deg away from the parking pose")
        torque = [s.get(IDS[j], "Torque_Enable") for j in ARM_JOINTS]
        if ending == "held" and not all(torque):
            out.append("a held arm lost its torque")
        if ending == "connect_failed" and (self.held and not all(torque)):
            out.append("a failed connect dropped an arm that was holding its pose")
        at_park = np.abs(s.arm_deg() - park).max() <= PARK_TOLERANCE_DEG
        if ending in ("completed", "parked") and (any(torque) or not at_park):
            out.append("the run ended without the arm parked and released")
        if ending == "parked_torque_on" and not at_park:
            out.append("the torque-off failure left the arm away from its parking pose")
        if r.bus.is_connected or r._owner.held:
            out.append("the bus or the port was left open")
        return out


def _packets(steps: int, seed: int, held: bool) -> int:
    ep = Episode(steps, seed, held)
    ending = ep.run()
    problems = ep.violations(ending, {"completed"})
    if problems:
        raise SystemExit(f"fault_harness: the clean episode fails: {problems}")
    return ep.servos.packets


def run_widowx(args) -> tuple[Counter, list[str], int]:
    endings, problems, count = Counter(), [], 0
    retries = 3  # WidowXConfig.bus_retries' default: a burst of 4 failed tries outlasts them
    for held in (False, True):
        n = _packets(args.steps, args.seed, held)
        for kind in (*KINDS_BUS, *KINDS_SIGNAL):
            for i in range(1, n + 1, args.every):
                ep = Episode(args.steps, args.seed, held)
                signals_at = None
                if kind == "glitch":
                    ep.servos.packet_hook, expect = (lambda k, i=i: k == i), {"completed"}
                elif kind == "burst":
                    ep.servos.packet_hook = lambda k, i=i: i <= k <= i + retries
                    expect = {"held", "completed", "connect_failed", "parked_torque_on"}
                elif kind == "dead":
                    ep.servos.packet_hook = lambda k, i=i: k >= i
                    expect = {"held", "connect_failed", "parked_torque_on"}
                else:
                    sigs = {"sigint": [signal.SIGINT], "sigterm": [signal.SIGTERM],
                        "two_sigints": [signal.SIGINT, signal.SIGINT]}[kind]  # fmt: skip
                    signals_at = {i: sigs}
                    expect = {"emergency"} if kind == "two_sigints" else {"parked", "completed"}
                ending = ep.run(signals_at)
                endings[(kind, ending)] += 1
                count += 1
                start = "held" if held else "parked"
                problems += [f"widowx ({start}) {kind} at packet {i}/{n}: {p}" for p in ep.violations(ending, expect)]
    return endings, problems, count


def run_widowx_sim(args) -> tuple[Counter, list[str], int]:
    """The same signals at every step of the same episode on widowx_sim (it has no bus to fail)."""
    from lerobot_ariel.graceful_stop import EmergencyStop, GracefulStop, StopRequested
    from lerobot_ariel.practice import rollout
    from lerobot_ariel.robots.widowx_sim import WidowXSim, WidowXSimConfig
    from lerobot_ariel.trial_envs import RobotTrialEnv, SimSuccess

    endings, problems, count = Counter(), [], 0
    robot = WidowXSim(WidowXSimConfig(task="duck_in_box", reset_after_success_s=0.0, reset_when_unreachable=False))
    lim = robot.config.limits
    for kind in KINDS_SIGNAL:
        for at in range(args.steps):
            rng = np.random.default_rng(args.seed)
            actor = lambda o, rng=rng: rng.uniform(-1, 1, 7)  # noqa: E731
            robot.connect()
            arm = robot.env.scene.robot
            goals, command = [], arm._command_arm

            def record(joints, command=command, arm=arm, goals=goals):
                goals.append((np.degrees(np.asarray(joints)), np.degrees(arm.joint_positions())))
                command(joints)

            arm._command_arm = record
            env = RobotTrialEnv(robot, "duck_in_box", "duck_out_of_box", {}, SimSuccess(robot))
            send = robot.send_action
            sent = []

            def send_and_signal(action, send=send, sent=sent, at=at, kind=kind):
                if len(sent) == at:
                    for sig in {"sigint": [signal.SIGINT], "sigterm": [signal.SIGTERM],
                                "two_sigints": [signal.SIGINT, signal.SIGINT]}[kind]:  # fmt: skip
                        os.kill(os.getpid(), sig)
                sent.append(send(action))
                return sent[-1]

            robot.send_action = send_and_signal
            ending = "completed"
            with GracefulStop(announce=lambda line: None) as stop:
                try:
                    try:
                        rollout(env, actor, env.arm_reset(), args.steps,
                                ["observation.state"])  # fmt: skip
                    except EmergencyStop:
                        ending = "emergency"
                    except StopRequested:
                        ending = "parked"
                    finally:
                        parked_before_close = robot.parked
                        env.close()
                except EmergencyStop:
                    ending = "emergency"
                if stop.emergency:
                    ending = "emergency"
            del robot.send_action
            expect = {"emergency"} if kind == "two_sigints" else {"parked"}
            out = [] if ending in expect else [f"ended {ending!r}"]
            if ending == "parked" and (parked_before_close or robot.is_connected):
                out.append("not parked by the close, or left connected")
            for g, before in goals:
                if np.abs(g - before).max() > lim.max_joint_step_deg + 0.5:
                    out.append(f"a joint target {np.abs(g - before).max():.1f} deg from the joints")
            endings[(kind, ending)] += 1
            count += 1
            problems += [f"widowx_sim {kind} at step {at}: {p}" for p in out]
    return endings, problems, count


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=6, help="actions in the trial")
    ap.add_argument("--every", type=int, default=1, help="inject at every n-th packet (1: all of them)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)  # the robot's one-line warnings, 1,000 times over: not here
    if "HF_LEROBOT_CALIBRATION" not in os.environ:  # the fake arm's calibration: a throwaway folder, removed at exit
        scratch = tempfile.mkdtemp(prefix="ariel-fault-calibration-")
        atexit.register(shutil.rmtree, scratch, ignore_errors=True)
        os.environ["HF_LEROBOT_CALIBRATION"] = scratch
    t0 = time.monotonic()
    endings, problems, count = run_widowx(args)
    sim_endings, sim_problems, sim_count = run_widowx_sim(args)
    wall = time.monotonic() - t0
    print("| robot | injection | endings | injections |\n|---|---|---|---:|")
    for robot, table in (("widowx", endings), ("widowx_sim", sim_endings)):
        for kind in dict.fromkeys(k for k, _ in table):
            ends = ", ".join(f"{e} {n}" for (k, e), n in sorted(table.items()) if k == kind)
            print(f"| {robot} | {kind} | {ends} | {sum(n for (k, _), n in table.items() if k == kind)} |")
    all_problems = problems + sim_problems
    print(f"\n{count + sim_count} injections ({count} on widowx, {sim_count} on widowx_sim) in {wall:.0f} s; "
          f"{len(all_problems)} violations")  # fmt: skip
    for p in all_problems[:20]:
        print(f"- {p}")
    result = {"injections": count + sim_count, "widowx": count, "widowx_sim": sim_count,
              "violations": all_problems, "wall_s": round(wall, 1),
              "endings": {f"{r}:{k}:{e}": n for r, t in (("widowx", endings), ("widowx_sim", sim_endings))
                          for (k, e), n in t.items()}}  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 1 if all_problems else 0


if __name__ == "__main__":
    sys.exit(main())
