"""Where a sweep's jobs run: local processes on this machine (the default), or a cluster through submitit.

submitit (Meta's, on PyPI) rather than Ray: every job here is already a stand-alone command line that writes
its own folder, which is what SLURM runs natively; submitit submits such commands from Python with no
daemon or cluster service of its own to set up, which Ray needs on every node. Both engines run a job only
once its dependencies are done, and both leave the same marker (``job_done.json``) in the sweep folder,
so a sweep started on one machine (or engine) goes on from its folder on another.

Resume, per stage: ``ariel-collect`` and ``ariel-finetune --resume=true`` go on from their own partial
output; ``lerobot-train`` resumes from its last checkpoint (``--resume=true``) or starts again when it wrote
none; a merge or an evaluation starts again (seconds to minutes).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..dataset_txn import atomic_write_text
from .plan import Job

DONE = "job_done.json"


@dataclass
class SweepResult:
    done: list[str] = field(default_factory=list)  # finished now or before
    ran: list[str] = field(default_factory=list)  # finished in this call
    failed: dict[str, str] = field(default_factory=dict)  # key -> its log file
    skipped: list[str] = field(default_factory=list)  # a dependency failed
    stopped: bool = False  # the time budget ran out first

    @property
    def complete(self) -> bool:
        return not (self.failed or self.skipped or self.stopped)


def marker(root: Path, job: Job) -> Path:
    return root / "jobs" / f"{job.key}.json".replace("/", "__")


def is_done(root: Path, job: Job) -> bool:
    return marker(root, job).exists()


def done_info(root: Path, job: Job) -> dict:
    try:
        return json.loads(marker(root, job).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def log_path(root: Path, job: Job) -> Path:
    return root / "logs" / f"{job.key.replace('/', '__')}.log"


def command_for(root: Path, job: Job) -> list[str] | None:
    """The command that brings ``job`` to done from whatever its folder holds; None: it is already done."""
    folder = job.folder(root)
    if job.stage == "collect":
        partial = folder.with_name(f".{folder.name}.partial")
        if (folder / "meta" / "info.json").exists() and not partial.exists():
            return None  # finished, killed before its marker was written
        return job.argv
    if job.stage == "merge":
        shutil.rmtree(folder, ignore_errors=True)  # a merge is quick: redo it whole
        return job.argv
    if job.stage == "train":
        if job.resume_argv and Path(job.resume_argv[1].split("=", 1)[1]).exists():
            return job.resume_argv
        shutil.rmtree(folder, ignore_errors=True)  # killed before its first checkpoint
        return job.argv
    return job.argv  # finetune (--resume=true), generalization (rewritten whole)


def _prepare(root: Path, job: Job, res: SweepResult) -> list[str] | None:
    """The command to start ``job`` with, its folder's parent made; None (and marked done) if it is done."""
    argv = command_for(root, job)
    if argv is None:
        mark_done(root, job, 0.0, job.argv)
        res.done.append(job.key)
        return None
    job.folder(root).parent.mkdir(parents=True, exist_ok=True)
    return argv


def mark_done(root: Path, job: Job, wall_s: float, argv: list[str]) -> None:
    path = marker(root, job)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        path,
        json.dumps(
            {
                "key": job.key,
                "stage": job.stage,
                "wall_s": round(wall_s, 1),
                "command": argv,
                "info": job.info,
                "finished": time.time(),
            },
            indent=2,
        ),
    )


def _child_setup() -> None:
    """In the child, before exec: SIGINT back to its default (a sweep started in the background, `... &`, has it
    ignored, and the time budget stops jobs with it); on Linux, SIGKILL it when ariel-experiment dies (even by
    SIGKILL), so a killed sweep leaves no job running that its resume would start a second time. Every job
    resumes from a kill."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _env(threads: int | None) -> dict:
    env = dict(os.environ, HF_HUB_OFFLINE=os.environ.get("HF_HUB_OFFLINE", "1"))
    if threads:
        env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    return env


def run_local(
    jobs: list[Job], root: Path, workers: int = 1, deadline: float | None = None, progress=None
) -> SweepResult:
    """Run ``jobs`` (dependencies first) with up to ``workers`` at a time; stop launching at ``deadline``
    (a time.time()) and interrupt what still runs then (each job resumes later from its folder)."""
    res = SweepResult()
    by_key = {j.key: j for j in jobs}
    pending = []
    for j in jobs:
        (res.done if is_done(root, j) else pending).append(j.key)
    threads = max(1, (os.cpu_count() or 1) // max(1, workers))
    running: dict[str, tuple[subprocess.Popen, float, list[str], object]] = {}
    try:
        while pending or running:
            if deadline is not None and time.time() >= deadline:
                res.stopped = True
                break
            for key in list(pending):
                deps = by_key[key].deps
                if any(d in res.failed or d in res.skipped for d in deps):
                    pending.remove(key)
                    res.skipped.append(key)
                elif len(running) < workers and all(d in res.done for d in deps):
                    pending.remove(key)
                    job = by_key[key]
                    argv = _prepare(root, job, res)
                    if argv is None:
                        continue
                    log = log_path(root, job)
                    log.parent.mkdir(parents=True, exist_ok=True)
                    fh = open(log, "a")  # noqa: SIM115 - closed when the job ends
                    fh.write(f"$ {' '.join(argv)}\n")
                    fh.flush()
                    proc = subprocess.Popen(
                        argv,
                        stdout=fh,
                        stderr=subprocess.STDOUT,
                        env=_env(threads),
                        start_new_session=True,
                        preexec_fn=_child_setup,
                    )
                    running[key] = (proc, time.time(), argv, fh)
            for key, (proc, start, argv, fh) in list(running.items()):
                if proc.poll() is None:
                    continue
                fh.close()
                del running[key]
                if proc.returncode == 0:
                    mark_done(root, by_key[key], time.time() - start, argv)
                    res.done.append(key)
                    res.ran.append(key)
                else:
                    res.failed[key] = str(log_path(root, by_key[key]))
                if progress is not None:
                    progress(key, proc.returncode)
            time.sleep(0.2)
    finally:
        for _key, (proc, _start, _argv, fh) in running.items():  # the budget ran out, or Ctrl+C here
            _interrupt(proc)
            fh.close()
        if running:
            res.stopped = True
    return res


def _interrupt(proc: subprocess.Popen, grace_s: float = 60.0) -> None:
    """SIGINT the job's process group (ariel-finetune and lerobot-train stop as on Ctrl+C), then SIGKILL."""
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=grace_s)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


@dataclass
class SubmititArgs:
    cluster: str = "slurm"  # "slurm", or "local" (submitit's local executor: what the tests use)
    partition: str | None = None
    timeout_min: int = 120  # per job: a finetune job resumes from its folder if SLURM cuts it
    cpus_per_task: int = 2
    gpus_per_node: int = 0
    mem_gb: int = 16


def run_submitit(jobs: list[Job], root: Path, args: SubmititArgs, progress=None) -> SweepResult:
    """Each ready job as one submitit job; waves of ready jobs until all are done or one fails."""
    try:
        import submitit
    except ImportError as e:
        raise RuntimeError("--engine=submitit needs submitit: pip install 'lerobot_policy_ariel[cluster]'") from e
    res = SweepResult()
    executor = submitit.AutoExecutor(folder=str(root / "submitit" / "%j"), cluster=args.cluster)
    params = {
        "timeout_min": args.timeout_min,
        "cpus_per_task": args.cpus_per_task,
        "mem_gb": args.mem_gb,
        "name": "ariel-experiment",
    }
    if args.cluster == "slurm":
        params.update(slurm_partition=args.partition, gpus_per_node=args.gpus_per_node)
    executor.update_parameters(**{k: v for k, v in params.items() if v is not None})
    by_key = {j.key: j for j in jobs}
    pending = [j.key for j in jobs if not is_done(root, j)]
    res.done = [j.key for j in jobs if is_done(root, j)]
    while pending:
        ready = [k for k in pending if all(d in res.done for d in by_key[k].deps)]
        blocked = [k for k in pending if any(d in res.failed or d in res.skipped for d in by_key[k].deps)]
        for k in blocked:
            pending.remove(k)
            res.skipped.append(k)
        if not ready:
            break
        wave = []
        for key in ready:
            pending.remove(key)
            job = by_key[key]
            argv = _prepare(root, job, res)
            if argv is None:
                continue
            fn = submitit.helpers.CommandFunction(argv, env=_env(args.cpus_per_task))
            wave.append((key, argv, time.time(), executor.submit(fn)))
        for key, argv, start, sjob in wave:
            try:
                text = sjob.result()
                ok = True
            except Exception as e:  # noqa: BLE001 - submitit re-raises the job's failure; it goes in the log
                text, ok = str(e), False
            log = log_path(root, by_key[key])
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(f"$ {' '.join(argv)}\n{text}")
            if ok:
                mark_done(root, by_key[key], time.time() - start, argv)
                res.done.append(key)
                res.ran.append(key)
            else:
                res.failed[key] = str(log)
            if progress is not None:
                progress(key, 0 if ok else 1)
    return res
