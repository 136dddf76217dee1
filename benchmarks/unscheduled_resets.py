"""Why the reset-free loop needed a person: where the object was at the end of each trial that left the
scene unusable, and what the arm did in that trial.

Reads finished ``ariel-finetune`` runs (their ``metrics.jsonl`` history and the ``online_data`` they
recorded): for every unscheduled external reset before trial t, trial t-1 is the one that broke the
scene. Its last recorded frame gives the object's and the gripper's positions (one action before the
end: the recorder stores the observation each action was taken from). Prints counts by the direction
of the breaking trial, by where the object went (which side of the arm's reach, off the table) and by
what happened to it (carried: faster than the gripper ever moved: flung; else lifted above the table:
carried; else pushed), how it left the hand (out of a closed gripper, or let go), and how many trials in a row
broke the scene. Then every grasp of every trial that lifted the object, by how far the object's centre was off
the tool's across the fingers when they closed, and how often the object then left the closed gripper: an
object gripped near its edge is squeezed out when the arm moves fast. With ``--plot`` also a top-down scatter
of the end positions against the reach box and the spawn area.

    python benchmarks/unscheduled_resets.py outputs/experiments_cpu/runs/ariel_*_seed*-* --plot out.png
"""

from __future__ import annotations

import argparse
import glob
import json
from collections import Counter
from pathlib import Path

import numpy as np

from lerobot_ariel.sim.robot import RobotSettings
from lerobot_ariel.sim.scene import SceneSettings

HAND_M = 0.04  # an object centre this close to the tool centre is in the hand
LIFT_M = 0.03  # a grasp lifted the object if its centre rose this far above where it rested
OUT_M = 0.06  # an object held and then this far from the tool, the gripper still closed, left the gripper
OFFSET_BINS_M = (0.0, 0.005, 0.01, 0.02, 0.04)


def _frames(run: Path):
    import pandas as pd

    files = sorted(glob.glob(str(run / "online_data" / "data" / "*" / "*.parquet")))
    if not files:
        raise SystemExit(f"{run}: no online_data/data/*/*.parquet (not an ariel-finetune run folder?)")
    cols = ["episode_index", "frame_index", "observation.state", "observation.environment_state"]
    return pd.concat([pd.read_parquet(f, columns=cols) for f in files]).sort_values(["episode_index", "frame_index"])


def _closing_axis(tcp_quat: np.ndarray) -> np.ndarray:
    """The world direction the fingers close along, for the tool orientation ``tcp_quat`` (x, y, z, w): world x
    at the simulator's gripper-down orientation, turned with the tool."""
    from scipy.spatial.transform import Rotation

    from lerobot_ariel.sim.robot import DOWN_ORIENTATION

    turn = Rotation.from_quat(tcp_quat) * Rotation.from_quat(DOWN_ORIENTATION).inv()
    return turn.apply([1.0, 0.0, 0.0])


def offset_across_along(offset: np.ndarray, axis: np.ndarray) -> tuple[float, float]:
    """The horizontal offset's distances across and along the fingers' closing ``axis`` (a unit 2-vector).
    Across is the cross product, not sqrt(|offset|^2 - along^2), whose rounding goes below 0 for an offset
    along the axis."""
    return abs(float(offset[0] * axis[1] - offset[1] * axis[0])), abs(float(offset @ axis))


def grasps(run: Path) -> list[dict]:
    """Every closing of the gripper that lifted the object: the object's offset from the tool across and along
    the fingers at the closing frame, and whether it then left the still-closed gripper."""
    out = []
    for _, ep in _frames(run).groupby("episode_index"):
        env = np.stack(ep["observation.environment_state"].to_numpy())
        state = np.stack(ep["observation.state"].to_numpy())
        closed = state[:, 15] == 0
        for c in np.flatnonzero(~closed[:-1] & closed[1:]) + 1:
            end = c
            while end + 1 < len(state) and closed[end + 1]:
                end += 1
            obj, tool = env[c : end + 1, :3], state[c : end + 1, 6:9]
            if obj[:, 2].max() - env[c, 2] < LIFT_M:
                continue
            dist = np.linalg.norm(obj - tool, axis=1)
            held = np.flatnonzero(dist < HAND_M)
            axis = _closing_axis(state[c, 9:13])[:2]
            axis /= np.linalg.norm(axis)
            across, along = offset_across_along(env[c, :2] - state[c, 6:8], axis)
            out.append({
                "across": across, "along": along,
                "ejected": bool(len(held) and (dist[held[0]:] > OUT_M).any()),
            })  # fmt: skip
    return out


def grasp_table(rows: list[dict]) -> list[str]:
    """Lines: lifting grasps by their offset across the fingers, how many left the closed gripper."""
    lines = [f"  {len(rows)} grasps lifted the object, {sum(r['ejected'] for r in rows)} of them left the closed "
             "gripper; by the object's offset from the tool across the fingers when they closed:"]  # fmt: skip
    edges = OFFSET_BINS_M
    for lo, hi in zip(edges, (*edges[1:], np.inf), strict=True):
        b = [r for r in rows if lo <= r["across"] < hi]
        if b:
            k = sum(r["ejected"] for r in b)
            span = f"{lo * 1000:.0f}-{hi * 1000:.0f} mm" if np.isfinite(hi) else f">= {lo * 1000:.0f} mm"
            lines.append(f"    {span}: {k} of {len(b)} left the gripper ({k / len(b):.0%})")
    return lines


def breaking_trials(run: Path) -> list[dict]:
    """One row per unscheduled reset: the trial before it, where the object ended, what the arm did."""
    scene, robot = SceneSettings(), RobotSettings()
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
    history = {r["trial"]: r for r in rows if r.get("kind") == "train"}
    frames = _frames(run)
    episodes = {int(e): g for e, g in frames.groupby("episode_index")}
    out = []
    for t, r in sorted(history.items()):
        if r["external_reset"] != "unscheduled" or t - 1 not in episodes:
            continue
        before = history.get(t - 1, {})
        ep = episodes[t - 1]
        env = np.stack(ep["observation.environment_state"].to_numpy())
        state = np.stack(ep["observation.state"].to_numpy())
        obj, ee = env[-1, :3], state[-1, 6:9]
        lifted = float(env[:, 2].max() - scene.table_z) > 0.06
        # speeds per action (an action that opens or closes the gripper simulates its extra substeps), while
        # the object is still above the table (a fall off its edge is not a throw)
        toggled = np.diff(state[:, 15]) != 0
        substeps = scene.physics.substeps_per_action + toggled * robot.gripper_toggle_substeps
        seconds = substeps * scene.physics.timestep
        on = env[:-1, 2] > scene.table_z - 0.02
        obj_speed = (np.linalg.norm(np.diff(env[:, :3], axis=0), axis=1) / seconds)[on]
        ee_speed = np.linalg.norm(np.diff(state[:, 6:9], axis=0), axis=1) / seconds
        top = robot.xyz_action_scale / (scene.physics.timestep * scene.physics.substeps_per_action)
        flung = len(obj_speed) > 0 and obj_speed.max() > max(1.5 * ee_speed.max(), top)
        # how the object left the hand: the first frame after the last one it was within HAND_M of the tool
        # centre, with the gripper's latched state then (closed: it slipped or was squeezed out of the
        # fingers, not let go; a carrying limit or box only helps against what is let go)
        near = np.flatnonzero(np.linalg.norm(env[:, :3] - state[:, 6:9], axis=1) < HAND_M)
        if len(near) and lifted:
            after = min(int(near.max()) + 1, len(state) - 1)
            left_hand = "out of a closed gripper" if state[after, 15] == 0 else "let go (gripper open)"
        else:
            left_hand = "never lifted in the hand"
        side = []
        lo, hi = np.subtract(robot.workspace_low[:2], 0.02), np.add(robot.workspace_high[:2], 0.02)
        for axis, name in ((0, "x"), (1, "y")):
            if obj[axis] < lo[axis]:
                side.append(f"{name}<reach")
            elif obj[axis] > hi[axis]:
                side.append(f"{name}>reach")
        out.append({
            "run": run.name, "trial": t - 1, "direction": before.get("direction", "?"),
            "z_task": before.get("z_task", "?"),
            "cause": "off the table" if "fell off" in r["reset_cause"] else "out of reach",
            "side": "+".join(side) or "within reach, below the table",
            "how": "flung" if flung else ("carried" if lifted else "pushed"), "left_hand": left_hand,
            "object_speed": float(obj_speed.max()) if len(obj_speed) else 0.0, "obj": obj, "ee": ee,
            "gripper_to_object": float(np.linalg.norm(obj - ee)),
            "after_a_reset": bool(before.get("external_reset")),
        })  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="ariel-finetune output folders")
    ap.add_argument("--plot", type=Path, help="write a top-down scatter of the end positions here")
    args = ap.parse_args(argv)
    for run in args.runs:
        if not (run / "metrics.jsonl").is_file():
            raise SystemExit(f"{run}: no metrics.jsonl (not an ariel-finetune run folder?)")
    events, trials = [], 0
    for run in args.runs:
        events += breaking_trials(run)
        trials += sum(1 for line in (run / "metrics.jsonl").read_text().splitlines() if '"kind": "train"' in line)
    print(f"{len(args.runs)} runs, {trials} trials, {len(events)} unscheduled resets")
    for key in ("direction", "cause", "side", "how", "left_hand", "after_a_reset"):
        print(f"  by {key}: " + ", ".join(f"{k}: {v}" for k, v in Counter(e[key] for e in events).most_common()))
    pair = Counter((e["direction"], e["how"], e["cause"]) for e in events)
    print("  direction x how x cause: " + ", ".join(f"{'/'.join(map(str, k))}: {v}" for k, v in pair.most_common()))
    z = Counter(e["z_task"] for e in events)
    print("  z of the breaking trial (its nearest prior task): " + ", ".join(f"{k}: {v}" for k, v in z.most_common(6)))
    speed = np.asarray([e["object_speed"] for e in events if e["how"] == "flung"])
    if len(speed):
        physics = SceneSettings().physics
        top = RobotSettings().xyz_action_scale / (physics.timestep * physics.substeps_per_action)
        print(f"  flung objects' top speed: median {np.median(speed):.2f} m/s (a full-scale action's commanded speed: {top:.2f} m/s)")
    dist = np.asarray([e["gripper_to_object"] for e in events])
    if len(dist):
        print(f"  gripper-to-object at the end: median {np.median(dist):.3f} m, {np.mean(dist < 0.05):.0%} within 5 cm")
    rows = [g for run in args.runs for g in grasps(run)]
    if rows:
        print("\n".join(grasp_table(rows)))
    if args.plot:
        _plot(events, args.plot)
        print(f"plot: {args.plot}")


def _plot(events: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scene, robot = SceneSettings(), RobotSettings()
    fig, ax = plt.subplots(figsize=(6, 5))
    (x0, y0), (x1, y1) = robot.workspace_low[:2], robot.workspace_high[:2]
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", label="gripper's reach"))
    (x0, y0), (x1, y1) = scene.spawn_low, scene.spawn_high
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="green", label="spawn area"))
    markers = {("forward", "out of reach"): "o", ("backward", "out of reach"): "s",
               ("forward", "off the table"): "x", ("backward", "off the table"): "+"}  # fmt: skip
    for (d, cause), marker in markers.items():
        pts = np.asarray([e["obj"][:2] for e in events if e["direction"] == d and e["cause"] == cause])
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], marker=marker, label=f"after a {d} trial: {cause} ({len(pts)})")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Where the object was when the scene needed a person")
    ax.axis("equal")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
