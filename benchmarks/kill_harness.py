"""Kill ``ariel-finetune`` or ``ariel-collect`` with SIGKILL at random instants, resume each time, check nothing is lost.

    python benchmarks/kill_harness.py finetune --policy PATH --prior ROOT [--kills 20 --trials 60]
    python benchmarks/kill_harness.py collect [--kills 20 --tasks cube_in_box,duck_in_bowl --trajectories 40]
    python benchmarks/kill_harness.py finetune --robot widowx_sim --signal SIGINT --policy IMAGE_POLICY ...

``--signal SIGINT`` or ``SIGTERM`` stops each attempt as a person or a supervisor would instead (the run
then parks a robot and exits on its own, within a minute, else it is killed); ``--robot widowx_sim`` runs
the fine-tuning through the robot interface (an image policy and image prior data).

First one uninterrupted reference run measures the run's length. Then the same command is started again and
again (the very command a supervisor would rerun: ``--resume=true`` for fine-tuning, the unchanged command
for collection), each attempt killed after a delay drawn uniformly over what is left of the run, start-up
included; after ``--kills`` kills it runs to the end. After every kill the trajectories on disk are read as
the next run will read them, and must extend those seen after the kill before (nothing finished is lost).
At the end:
- fine-tuning: one episode per trial, in trial order, each agreeing with the loop history (direction, task
  vector, external reset); no duplicates, nothing pending, no half-committed folder left;
- collection: the dataset equals the reference run's, frame for frame, and the work folder is gone.
It prints a table of the figures (kills, resumes, lost, duplicated, time from process start to the first new
trial of each resume) and exits non-zero if a check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import shlex
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent
STATE_KEYS = ["observation.state", "observation.environment_state"]


class Attempt:
    """One start of the command, its stdout lines time-stamped from the start."""

    starter = None  # with --warm_start: the warm server (lerobot_ariel/experiments/warm_start.py) it forks from

    def __init__(self, cmd: list[str], log: Path, stop_signal: int = signal.SIGKILL):
        self.stop_signal = stop_signal
        self.start = time.monotonic()
        self.lines: list[tuple[float, str]] = []
        self.ended = threading.Event()
        if self.starter is None:
            self.log = open(log, "a")  # noqa: SIM115 - closed in wait()
            env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONUNBUFFERED": "1"}
            # a session of its own: its process group is the run and every process it starts
            self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.log, text=True, env=env,
                                         start_new_session=True)  # fmt: skip
            self.reader = threading.Thread(target=self._read, daemon=True)
        else:  # forked warm, in a session of its own too, writing stdout and stderr to the log: read back from it
            self.log = None
            log.touch()
            offset = log.stat().st_size
            self.proc = self.starter.start(cmd, log)
            self.reader = threading.Thread(target=self._tail, args=(log, offset), daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append((time.monotonic() - self.start, line.rstrip()))
            self.log.write(line)

    def _tail(self, log: Path, offset: int):
        with open(log, errors="replace") as fh:
            fh.seek(offset)
            part = ""
            while True:
                ended = self.ended.is_set()  # before the read: what the job wrote until it ended is read after
                chunk = fh.read()
                *lines, part = (part + chunk).split("\n")
                now = time.monotonic() - self.start
                self.lines.extend((now, line.rstrip()) for line in lines)
                if ended and not chunk:
                    if part:  # a last line the job ended without a newline
                        self.lines.append((now, part.rstrip()))
                    return
                time.sleep(0.02)

    def wait(self, timeout: float | None) -> bool:
        """True if it ended by itself within ``timeout``; else it is killed with SIGKILL."""
        try:
            self.proc.wait(timeout=timeout)
            ended = True
        except subprocess.TimeoutExpired:
            # the main process only, as the OOM killer, a crash, a person's Ctrl-C or a supervisor would
            self.proc.send_signal(self.stop_signal)
            try:
                self.proc.wait(timeout=None if self.stop_signal == signal.SIGKILL else 60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            ended = False
        self.ended.set()
        self.reader.join(5)
        if self.log is not None:
            self.log.close()
        return ended

    def survivors(self, cap_s: float = 30.0) -> float:
        """Seconds a process the run started outlives its main one (a spawned worker still importing only
        sees its parent gone once it runs); killed at ``cap_s``."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < cap_s:
            try:
                os.killpg(self.proc.pid, 0)
            except ProcessLookupError:
                return time.monotonic() - t0
            time.sleep(0.05)
        os.killpg(self.proc.pid, signal.SIGKILL)
        return cap_s

    def first(self, text: str) -> float | None:
        return next((t for t, line in self.lines if text in line), None)


def _wait_for(path: Path, proc: subprocess.Popen, start: float, timeout: float = 1800) -> float:
    while not path.exists():
        if proc.poll() is not None or time.monotonic() - start > timeout:
            raise SystemExit(f"kill_harness: the reference run ended before {path} appeared")
        time.sleep(0.02)
    return time.monotonic() - start


# ---- fine-tuning ---------------------------------------------------------------------------------
def finetune_snapshot(out: Path, keys: list[str] = STATE_KEYS) -> list[tuple]:
    """What a resumed run will find: (direction, task-vector argmax, external, first action) per trajectory.

    Read from a copy, recovered as a resume would: the run itself must find what the kill left."""
    from lerobot_ariel.online.recorder import TrajectoryRecorder

    with tempfile.TemporaryDirectory() as tmp:
        for p in out.iterdir():
            if p.name.startswith("online_data"):
                (shutil.copytree if p.is_dir() else shutil.copy2)(p, Path(tmp) / p.name)
        rec = TrajectoryRecorder(Path(tmp) / "online_data", "local/x", {}, {}, flush_every=10**9)
        return [
            (bool(backward), int(np.argmax(z)), bool(external), tuple(np.round(frames["action"][0], 5)))
            for frames, z, backward, external, _ in rec.trajectories(keys)
        ]


def check_finetune(out: Path, trials: int, snapshot: list[tuple], keys: list[str] = STATE_KEYS) -> list[str]:
    from lerobot_ariel.online.recorder import TrajectoryRecorder

    problems = []
    state = json.loads((out / "loop_state.json").read_text())
    if state["trial"] != trials or [h["trial"] for h in state["history"]] != list(range(trials)):
        problems.append(f"loop history is not trials 0..{trials - 1}")
    rec = TrajectoryRecorder(out / "online_data", "local/x", {}, {}, flush_every=10**9)
    if rec.pending():
        problems.append(f"{len(rec.pending())} trajectories still pending")
    if rec.num_episodes != trials:
        problems.append(f"the online dataset has {rec.num_episodes} episodes for {trials} trials")
    final = finetune_snapshot(out, keys)
    if final[: len(snapshot)] != snapshot:
        problems.append("a trajectory finished before a kill is missing or changed")
    tasks = json.loads((out / "final" / "pretrained_model" / "config.json").read_text())["tasks"]
    for i, ((backward, z_arg, external, _), h) in enumerate(zip(final, state["history"], strict=False)):
        if (backward, tasks[z_arg], external) != (h["direction"] == "backward", h["z_task"], bool(h["external_reset"])):
            problems.append(f"episode {i} does not agree with trial {i} of the loop history")
            break
    leftovers = [p.name for p in out.iterdir() if p.name.startswith("online_data.")]
    if leftovers:
        problems.append(f"left behind: {leftovers}")
    return problems


def run_finetune(args, work: Path, rng: random.Random) -> dict:
    world = [f"--robot.type={args.robot}", f"--task={args.task}"] if args.robot else \
        ["--env.type=ariel_widowx", f"--env.task={args.task}"]  # fmt: skip
    keys = ["observation.state"] if args.robot else STATE_KEYS
    sig = getattr(signal, args.signal)

    def cmd(out: Path) -> list[str]:
        return [
            str(BIN / "ariel-finetune"), f"--policy.path={args.policy}", *world,
            f"--prior.root={args.prior}", f"--output_dir={out}", f"--total_trials={args.trials}",
            f"--external_reset_every={args.external_reset_every}", f"--warmup_trajectories={args.warmup}",
            f"--eval_every={args.eval_every}", f"--eval_episodes={args.eval_episodes}",
            f"--dataset_flush_every={args.flush_every}", "--updates_per_trajectory=5", "--resume=true",
            *shlex.split(args.finetune_args),
        ]  # fmt: skip

    ref = Attempt(cmd(work / "reference"), work / "reference.log")
    startup = _wait_for(work / "reference" / "online_data_pending" / "00000000.npz", ref.proc, ref.start)
    if not ref.wait(None) or ref.proc.returncode != 0:
        raise SystemExit(f"kill_harness: the reference run failed; see {work / 'reference.log'}")
    total = time.monotonic() - ref.start

    def one_run(i: int, kills_left: int, total: float) -> dict:
        out = work / f"killed{i}"
        return _kill_loop(
            kills_left, rng, lambda: Attempt(cmd(out), work / f"killed{i}.log", sig), total, startup,
            done_fraction=lambda: _loop_trial(out) / args.trials,
            snapshot=lambda: finetune_snapshot(out, keys) if (out / "online_data_pending").exists() else [],
            extends=lambda old, new: new[: len(old)] == old,
            check=lambda snap: check_finetune(out, args.trials, snap, keys),
            resume_marker="resumed at trial",
        )  # fmt: skip

    return _runs(args.kills, one_run, total, startup)


def _loop_trial(out: Path) -> int:
    try:
        return json.loads((out / "loop_state.json").read_text())["trial"]
    except (OSError, ValueError, KeyError):
        return 0


# ---- collection ----------------------------------------------------------------------------------
def collect_snapshot(root: Path) -> dict[str, int]:
    from lerobot_ariel.collect import work_dir

    work = work_dir(root)
    if root.exists() and not work.exists():
        return {"complete": 1}
    counts = {}
    for pair in sorted(p for p in work.glob("*") if p.is_dir() and p.name != "assembled"):
        done = pair / "done.json"  # complete: its trajectory files make way for its dataset
        counts[pair.name] = sum(s["trajectories"] for s in json.loads(done.read_text())["per_task"].values()) \
            if done.exists() else len(list(pair.glob("*.npz")))  # fmt: skip
    return counts


def _frames(root: Path):
    from lerobot_ariel.replay import read_local_dataset

    table, _, tasks = read_local_dataset(root)
    return table, tasks


def check_collect(root: Path, reference: Path) -> list[str]:
    from lerobot_ariel.collect import work_dir

    problems = []
    if work_dir(root).exists():
        problems.append(f"{work_dir(root)} was left behind")
    (a, ta), (b, tb) = _frames(root), _frames(reference)
    if ta != tb:
        problems.append("the task lists differ from the reference run's")
    if a.num_rows != b.num_rows:
        problems.append(f"{a.num_rows} frames, the reference run has {b.num_rows}")
    elif not a.equals(b):
        problems.append("the frames differ from the reference run's")
    return problems


def run_collect(args, work: Path, rng: random.Random) -> dict:
    def cmd(root: Path) -> list[str]:
        return [
            str(BIN / "ariel-collect"), f"--dataset.root={root}", "--dataset.repo_id=local/kill_harness",
            f"--tasks={args.tasks}", f"--trajectories_per_task={args.trajectories}", f"--steps={args.steps}",
            f"--external_reset_every={args.external_reset_every}", f"--workers={args.workers}", "--with_images=false",
        ]  # fmt: skip

    ref_root = work / "reference"
    ref = Attempt(cmd(ref_root), work / "reference.log")
    first = sorted(args.tasks.split(","))[0]
    startup = _wait_for(work / ".reference.partial" / first / "0000000.npz", ref.proc, ref.start)
    if not ref.wait(None) or ref.proc.returncode != 0:
        raise SystemExit(f"kill_harness: the reference run failed; see {work / 'reference.log'}")
    total = time.monotonic() - ref.start
    n_total = 2 * args.trajectories * len(args.tasks.split(","))

    def one_run(i: int, kills_left: int, total: float) -> dict:
        root = work / f"killed{i}"
        partial = work / f".killed{i}.partial"

        def snapshot():
            return collect_snapshot(root) if partial.exists() or root.exists() else {}

        def done_fraction():
            snap = snapshot()
            return 1.0 if "complete" in snap else sum(snap.values()) / n_total

        def extends(old, new):
            return "complete" in new or all(new.get(k, 0) >= v for k, v in old.items())

        return _kill_loop(
            kills_left, rng, lambda: Attempt(cmd(root), work / f"killed{i}.log"), total, startup, done_fraction,
            snapshot, extends, check=lambda snap: check_collect(root, ref_root), resume_marker=None,
        )  # fmt: skip

    return _runs(args.kills, one_run, total, startup)


# ---- the loop ------------------------------------------------------------------------------------
def _runs(kills: int, one_run, total: float, startup: float) -> dict:
    """Runs in fresh folders, each killed until it ends, until ``kills`` kills in all (a short run may end
    before its next kill: the next run takes the rest)."""
    from tqdm import tqdm

    bar = tqdm(total=kills, desc="kills", unit="kill")
    out = {"kills": 0, "runs": 0, "attempts": 0, "resumes_ok": 0, "lost_events": 0, "problems": [],
           "kill_delays_s": [], "resume_to_first_trial_s": [], "outlived_s": []}  # fmt: skip
    while out["kills"] < kills or out["runs"] == 0:
        r = one_run(out["runs"], kills - out["kills"], total)
        out["runs"] += 1
        if r["attempts"] == 1:  # ran through without a kill: the run's length as it is now (load changes)
            total = min(total, r["last_attempt_s"])
        bar.update(r["kills"])
        for k in ("kills", "attempts", "resumes_ok", "lost_events", "problems", "kill_delays_s",
                  "resume_to_first_trial_s", "outlived_s"):  # fmt: skip
            out[k] += r[k]
        if r.get("error"):
            out["error"] = r["error"]
            break
    bar.close()
    out["run_s"], out["startup_s"] = round(total, 1), round(startup, 1)
    out["max_outlived_s"] = max(out["outlived_s"], default=0.0)
    return out


def _kill_loop(kills_wanted, rng, start, total, startup, done_fraction, snapshot, extends, check, resume_marker):
    """One run: started again and again with the same command, killed ``kills_wanted`` times, then to its end."""
    kills, lost, resumes_ok, resume_s, delays, outlived = 0, 0, 0, [], [], []
    snap = snapshot()
    attempts = 0
    while True:
        left = startup + (1.0 - done_fraction()) * (total - startup)
        delay = rng.uniform(0.0, left) if kills < kills_wanted else None
        attempt = start()
        attempts += 1
        ended = attempt.wait(delay)
        if resume_marker and attempts > 1:
            t = attempt.first(resume_marker)
            if t is not None:
                resume_s.append(t)
        if ended:
            if attempt.proc.returncode != 0:
                return {"error": f"attempt {attempts} exited with {attempt.proc.returncode}", "kills": kills,
                        "attempts": attempts, "resumes_ok": resumes_ok, "lost_events": lost, "problems": [],
                        "kill_delays_s": delays, "resume_to_first_trial_s": resume_s, "outlived_s": outlived}  # fmt: skip
            break
        kills += 1
        delays.append(round(delay, 2))
        outlived.append(attempt.survivors())
        new = snapshot()
        if not extends(snap, new):
            lost += 1
        snap = new
        resumes_ok += 1
    problems = check(snap)
    if outlived and max(outlived) >= 30.0:
        problems.append("a process of a killed run lived on for 30 s")
    return {"kills": kills, "attempts": attempts, "resumes_ok": resumes_ok, "lost_events": lost, "problems": problems,
            "kill_delays_s": delays, "resume_to_first_trial_s": [round(t, 2) for t in resume_s],
            "last_attempt_s": time.monotonic() - attempt.start, "outlived_s": [round(t, 2) for t in outlived]}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("finetune", "collect"))
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="of the kill instants")
    ap.add_argument("--work", type=Path, default=None, help="scratch folder (default: a new temporary one)")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder")
    ap.add_argument("--policy", type=Path, help="finetune: an offline ariel pretrained_model")
    ap.add_argument("--prior", type=Path, help="finetune: the prior dataset")
    ap.add_argument("--task", default="duck_in_box")
    ap.add_argument("--signal", default="SIGKILL", choices=("SIGKILL", "SIGINT", "SIGTERM"),
                    help="what stops each attempt (SIGINT: a person's Ctrl-C; SIGTERM: a supervisor)")
    ap.add_argument("--robot", default=None, choices=("widowx_sim",), help="finetune through the robot interface")
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--eval_every", type=int, default=20)
    ap.add_argument("--eval_episodes", type=int, default=2)
    ap.add_argument("--flush_every", type=int, default=4)
    ap.add_argument("--external_reset_every", type=int, default=10)
    ap.add_argument("--finetune_args", default="", help="finetune: more ariel-finetune flags, e.g. "
                    "'--explore_after_failures=1' (a setting whose state lives in the run's history)")
    ap.add_argument("--tasks", default="cube_in_box,duck_in_bowl", help="collect: forward tasks")
    ap.add_argument("--trajectories", type=int, default=40, help="collect: per task")
    ap.add_argument("--steps", type=int, default=20, help="collect: per trajectory")
    ap.add_argument("--workers", type=int, default=2, help="collect: processes")
    ap.add_argument("--warm_start", action="store_true",
                    help="fork each attempt from a process that has imported the command (as ariel-experiment's "
                         "jobs are): the kills then land in the command's own start-up, not in Python's imports, "
                         "and the resume figure leaves the imports out")  # fmt: skip
    args = ap.parse_args(argv)
    if args.what == "finetune" and (args.policy is None or args.prior is None):
        ap.error("finetune needs --policy and --prior")
    work = args.work or Path(tempfile.mkdtemp(prefix="ariel-kill-"))
    work.mkdir(parents=True, exist_ok=True)
    if any(work.iterdir()):
        ap.error(f"--work {work} is not empty: give a new folder (runs there are compared with what they find)")
    rng = random.Random(args.seed)
    t0 = time.monotonic()
    if args.warm_start:
        from lerobot_ariel.experiments.warm_start import WarmStarter

        module = f"lerobot_ariel.scripts.ariel_{args.what}"
        env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONUNBUFFERED": "1"}
        Attempt.starter = WarmStarter(["lerobot_ariel", module], env, work / "warm_start.log")
    try:
        result = run_finetune(args, work, rng) if args.what == "finetune" else run_collect(args, work, rng)
    finally:
        if Attempt.starter is not None:
            Attempt.starter.close()
    result["wall_s"] = round(time.monotonic() - t0, 1)
    failed = bool(result.get("error") or result.get("problems") or result.get("lost_events"))
    print(json.dumps(result, indent=2))
    rs = result.get("resume_to_first_trial_s") or []
    print("\n| command | kills | runs | resumes ok | lost | problems | uninterrupted run | resume -> first new trial |")
    print("|---|---:|---:|---:|---:|---|---:|---|")
    timing = f"median {statistics.median(rs):.1f} s, max {max(rs):.1f} s ({len(rs)})" if rs else "-"
    print(f"| ariel-{args.what} | {result.get('kills')} | {result.get('runs')} | {result.get('resumes_ok')} | "
          f"{result.get('lost_events')} | "
          f"{'; '.join(result.get('problems') or []) or result.get('error') or 'none'} | "
          f"{result.get('run_s', 0):.0f} s | {timing} |")  # fmt: skip
    if not args.keep and not failed and args.work is None:
        shutil.rmtree(work, ignore_errors=True)
    elif failed:
        print(f"kept for inspection: {work}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
