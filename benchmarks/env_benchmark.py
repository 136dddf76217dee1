"""Env throughput and reset times of the ARIEL WidowX sim, beside panda-gym's PandaPickAndPlace-v3.

    python benchmarks/env_benchmark.py [--steps 3000] [--json out.json]

Pinned to one core. ARIEL runs at the paper's physics settings (dt 1/240 s, 150 solver iterations,
10 substeps per action); actions come from the noisy scripted policy (what data collection does:
reaching, grasping, carrying) and, separately, uniformly at random. panda-gym (``pip install
panda-gym``, or the ``bench`` extra) runs its own defaults (dt 0.002 s, 20 substeps per action) with
a 48x48 TinyRenderer frame from ``render()`` every step, the way its users get pixels.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from datetime import date

import numpy as np

import lerobot_ariel  # noqa: F401
from lerobot_ariel.envs.widowx_env import WidowXPickPlaceEnv
from lerobot_ariel.scripted import ScriptedPickPlacePolicy, ScriptedSettings

TASKS = ("duck_in_bowl", "cube_in_box", "teddy_in_tray", "lego_on_plate")


def ariel_steps_per_second(obs_type: str, steps: int, actions: str, solver_iterations: int = 150) -> float:
    """Env steps per second (env.step only), averaged over a few training tasks."""
    total_time, total_steps = 0.0, 0
    for task in TASKS:
        env = WidowXPickPlaceEnv(task=task, obs_type=obs_type, image_size=48, solver_iterations=solver_iterations)
        policy = ScriptedPickPlacePolicy(env, ScriptedSettings(noise=0.1), seed=0)
        rng = np.random.default_rng(0)
        env.reset(seed=0)
        n = steps // len(TASKS)
        for i in range(n):
            if i % 30 == 0:  # a 30-step trajectory, reset-free as in collection
                env.reset_arm()
                policy.reset()
            a = policy() if actions == "scripted" else rng.uniform(-1, 1, 7).astype(np.float32)
            t = time.perf_counter()
            env.step(a)
            total_time += time.perf_counter() - t
        total_steps += n
        env.close()
    return total_steps / total_time


def ariel_reset_ms(kind: str, repeats: int) -> float:
    env = WidowXPickPlaceEnv(task="duck_in_bowl", obs_type="state")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    times = []
    for _ in range(repeats):
        for _ in range(5):  # move the arm and objects around first
            env.step(rng.uniform(-1, 1, 7).astype(np.float32))
        t = time.perf_counter()
        if kind == "arm":
            env.reset_arm()
        else:
            env.reset()
        times.append(time.perf_counter() - t)
    env.close()
    return float(np.median(times) * 1e3)


def panda_figures(steps: int, repeats: int) -> dict[str, float] | None:
    try:
        import gymnasium as gym
        import panda_gym  # noqa: F401
    except ImportError:
        return None
    out = {}
    for label, render in (("48x48 render", True), ("state only", False)):
        env = gym.make(
            "PandaPickAndPlace-v3", render_mode="rgb_array", renderer="Tiny", render_width=48, render_height=48
        )
        env.reset(seed=0)
        env.action_space.seed(0)
        elapsed = 0.0
        for _i in range(steps):
            a = env.action_space.sample()
            t = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            if render:
                env.render()
            elapsed += time.perf_counter() - t
            if term or trunc:
                env.reset()
        out[f"steps/s, {label}"] = steps / elapsed
        env.close()
    env = gym.make("PandaPickAndPlace-v3")
    env.reset(seed=0)
    times = []
    for _i in range(repeats):
        for _ in range(5):
            env.step(env.action_space.sample())
        t = time.perf_counter()
        env.reset()
        times.append(time.perf_counter() - t)
    out["full reset, ms"] = float(np.median(times) * 1e3)
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--resets", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rows: dict[str, dict[str, float]] = {"ariel_widowx": {}}
    a = rows["ariel_widowx"]
    for actions in ("scripted", "random"):
        a[f"steps/s, 48x48 image + state, {actions} actions"] = ariel_steps_per_second(
            "pixels_agent_pos", args.steps, actions
        )
        a[f"steps/s, state only, {actions} actions"] = ariel_steps_per_second("state", args.steps, actions)
    a["steps/s, 48x48 image + state, scripted, 50 solver iters"] = ariel_steps_per_second(
        "pixels_agent_pos", args.steps, "scripted", 50
    )
    a["steps/s, state only, scripted, 50 solver iters"] = ariel_steps_per_second("state", args.steps, "scripted", 50)
    a["arm-only reset, ms"] = ariel_reset_ms("arm", args.resets)
    a["full reset, ms"] = ariel_reset_ms("full", args.resets)
    panda = panda_figures(args.steps, args.resets)
    if panda is not None:
        rows["PandaPickAndPlace-v3"] = panda
    print(
        f"# env benchmark, {date.today()}, {platform.processor() or platform.machine()}, one core, "
        f"python {platform.python_version()}"
    )
    for env_name, figures in rows.items():
        print(f"\n{env_name}")
        for k, v in figures.items():
            print(f"  {k:54s} {v:10.1f}")
    if panda is None:
        print("\n(panda-gym not installed: pip install panda-gym for the side-by-side figures)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
