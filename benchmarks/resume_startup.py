"""How long a resumed ``ariel-finetune`` takes from process start to its first new trial, and where it goes.

    python benchmarks/resume_startup.py --policy PATH --prior ROOT [--trials_before 40 --repeats 5]

Runs ``ariel-finetune`` (the README quickstart's settings) until the loop state passes ``--trials_before`` trials,
kills it, then resumes it ``--repeats`` times, each time measuring from ``Popen`` to the line the run
prints just before its first new trial ("resumed at trial N"), and killing it there. Beside it, in the
same run, the floor no resume can go below: the time to start Python and import ``lerobot_ariel.online
.finetune`` (torch, LeRobot, datasets) in a fresh process. ``--profile`` also prints the top of a cProfile of
one resume's ``main()``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def _command(args, out: Path) -> list[str]:
    return [
        str(BIN / "ariel-finetune"), f"--policy.path={args.policy}", "--env.type=ariel_widowx",
        f"--env.task={args.task}", f"--prior.root={args.prior}", f"--output_dir={out}",
        f"--total_trials={max(160, args.trials_before + 1)}", "--external_reset_every=40", "--warmup_trajectories=20",
        "--eval_every=40", f"--eval_episodes={args.eval_episodes}", "--resume=true",
    ]  # fmt: skip


def _until(cmd: list[str], done, timeout: float = 1800) -> float:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONUNBUFFERED": "1"}
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        for line in proc.stdout:
            if done(line):
                return time.monotonic() - start
            if time.monotonic() - start > timeout:
                break
        raise SystemExit(f"resume_startup: the run ended without the line it waited for ({cmd[0]})")
    finally:
        proc.kill()
        proc.wait()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True, help="an offline ariel pretrained_model directory")
    ap.add_argument("--prior", type=Path, required=True, help="the prior LeRobotDataset it was trained on")
    ap.add_argument("--task", default="duck_in_box")
    ap.add_argument("--trials_before", type=int, default=40, help="trials the first run does before it is killed")
    ap.add_argument("--repeats", type=int, default=5, help="resumes (and import-floor measurements)")
    ap.add_argument("--eval_episodes", type=int, default=10, help="per direction, every 40 trials (the quickstart's)")
    ap.add_argument("--profile", action="store_true", help="also print a cProfile of one resume")
    args = ap.parse_args(argv)
    out = Path(tempfile.mkdtemp(prefix="ariel-resume-")) / "run"
    try:
        return _measure(args, out)
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)


def _measure(args: argparse.Namespace, out: Path) -> int:
    cmd = _command(args, out)

    def past(line: str) -> bool:
        try:
            return json.loads((out / "loop_state.json").read_text())["trial"] >= args.trials_before
        except (OSError, ValueError, KeyError):
            return False

    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    proc = subprocess.Popen(cmd[:-1], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)  # not resumed
    while not past(""):
        if proc.poll() is not None:
            raise SystemExit("resume_startup: the first run ended early")
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    resumes = [_until(cmd, lambda line: "resumed at trial" in line) for _ in range(args.repeats)]
    imports = []
    for _ in range(args.repeats):
        t = time.monotonic()
        subprocess.run([sys.executable, "-c", "import lerobot_ariel.online.finetune"], check=True, env=env)
        imports.append(time.monotonic() - t)
    print(f"| process start -> first new trial of a resume | median {statistics.median(resumes):.2f} s "
          f"(min {min(resumes):.2f}, max {max(resumes):.2f}, {len(resumes)} resumes at trial >= "
          f"{args.trials_before}) |")
    print(f"| process start -> imports done (the floor) | median {statistics.median(imports):.2f} s "
          f"(min {min(imports):.2f}, max {max(imports):.2f}) |")  # fmt: skip
    if args.profile:
        prof = out.parent / "resume.prof"
        subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), str(BIN / "ariel-finetune"), *cmd[1:],
                        "--total_trials=1"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        import pstats

        pstats.Stats(str(prof)).sort_stats("cumulative").print_stats(30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
