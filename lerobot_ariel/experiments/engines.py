"""Where a sweep's jobs run: local processes on this machine (the default), or a cluster through submitit.

submitit (Meta's, on PyPI) rather than Ray: every job here is already a stand-alone command line that writes
its own folder, which is what SLURM runs natively; submitit submits such commands from Python with no
daemon or cluster service of its own to set up, which Ray needs on every node. Both engines run a job only
once its dependencies are done (the local engine and submitit's local executor start it then; SLURM holds it,
submitted at once, with ``--dependency=afterok``), and both leave the same marker in the sweep's ``jobs/``,
so a sweep started on one machine (or engine) goes on from its folder on another. The local engine forks the
jobs of our commands from one process that has imported torch and LeRobot (``warm_start.py``): 5-8 s less per
job, which is most of a toy job's time.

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
from .plan import ExperimentError, Job
from .warm_start import WarmStarter, WarmStartError, die_with_parent, entry_module, preload_for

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
    die_with_parent()


def _env(threads: int | None) -> dict:
    env = dict(os.environ, HF_HUB_OFFLINE=os.environ.get("HF_HUB_OFFLINE", "1"))
    if threads:
        env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    return env


def run_local(
    jobs: list[Job], root: Path, workers: int = 1, deadline: float | None = None, progress=None,
    warm_start: bool = True,
) -> SweepResult:  # fmt: skip
    """Run ``jobs`` (dependencies first) with up to ``workers`` at a time; stop launching at ``deadline``
    (a time.time()) and interrupt what still runs then (each job resumes later from its folder). With
    ``warm_start`` (Linux), jobs of our commands fork from one process that has imported them (warm_start.py)."""
    res = SweepResult()
    by_key = {j.key: j for j in jobs}
    pending = []
    for j in jobs:
        (res.done if is_done(root, j) else pending).append(j.key)
    threads = max(1, (os.cpu_count() or 1) // max(1, workers))
    running: dict[str, tuple[subprocess.Popen, float, list[str], object]] = {}
    starter = None
    warm = [by_key[k].argv for k in pending if entry_module(by_key[k].argv)]
    if warm_start and warm and sys.platform.startswith("linux"):
        starter = WarmStarter(preload_for(warm), _env(threads), root / "logs" / "warm_start.log")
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
                    proc = None
                    if starter is not None and entry_module(argv):
                        try:
                            proc = starter.start(argv, log)
                        except WarmStartError as e:  # what is left starts cold; the server's log says why
                            print(f"ariel-experiment: {e} (see {root / 'logs' / 'warm_start.log'}); starting "
                                  "jobs cold", file=sys.stderr)  # fmt: skip
                            starter.close()
                            starter = None
                    if proc is None:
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
        if starter is not None:
            starter.close()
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
    timeout_min: int = 120  # per job; a job SLURM cuts is submitted again by the next run of the same command
    cpus_per_task: int = 2
    gpus_per_node: int = 0
    mem_gb: int = 16
    poll_s: float = 5.0  # how often the driver looks at its jobs' markers and the queue


DRIVER_STATE = "submitit/driver_state.json"  # job key -> the scheduler's job id, written at each submission


class RunAndMark:
    """What a submitit job runs, on its node: the command that brings the job to done from whatever its folder
    holds then (``command_for``), and its done marker after it succeeds. The marker is written by the job, not
    the driver, so a job that ends while no driver runs is still seen as done."""

    def __init__(self, root: Path, job: Job, threads: int):
        self.root, self.job, self.threads = root, job, threads

    def __call__(self) -> None:
        import fcntl

        # A driver killed between submitting a job and writing its id down submits it again when rerun; the
        # second copy waits here for the first and then finds it done, so the job never runs twice at once.
        lock = marker(self.root, self.job).with_suffix(".lock")
        lock.parent.mkdir(parents=True, exist_ok=True)
        with open(lock, "a") as held:
            try:
                fcntl.flock(held, fcntl.LOCK_EX)
            except OSError:  # a shared file system without locks: the scheduler's job names still guard it
                pass
            if is_done(self.root, self.job):
                return
            argv = command_for(self.root, self.job)
            if argv is None:
                mark_done(self.root, self.job, 0.0, self.job.argv)
                return
            self.job.folder(self.root).parent.mkdir(parents=True, exist_ok=True)
            log = log_path(self.root, self.job)
            log.parent.mkdir(parents=True, exist_ok=True)
            start = time.time()
            with open(log, "a") as fh:
                fh.write(f"$ {' '.join(argv)}\n")
                fh.flush()
                rc = subprocess.run(argv, stdout=fh, stderr=subprocess.STDOUT, env=_env(self.threads)).returncode
            if rc != 0:
                raise RuntimeError(f"{self.job.key} exited with status {rc}: see {log}")
            mark_done(self.root, self.job, time.time() - start, argv)


def slurm_name(root: Path, job: Job) -> str:
    """The SLURM job name of ``job`` in the sweep at ``root``: unique per sweep and job, so a rerun finds a job
    an earlier driver submitted but was killed before writing its id down."""
    import hashlib

    return "ariel-" + hashlib.sha1(f"{root.resolve()}\0{job.key}".encode()).hexdigest()[:16]


_NO_SLURM = ("--submitit.cluster=slurm needs SLURM's commands (srun, sbatch, squeue) on PATH: run it on a SLURM "
             "login node, or use --submitit.cluster=local")


def _squeue(*args: str) -> str:
    try:
        out = subprocess.run(["squeue", "--noheader", *args], capture_output=True, text=True)
    except FileNotFoundError:
        raise ExperimentError(_NO_SLURM) from None
    return out.stdout if out.returncode == 0 else ""


def _queued_by_name(root: Path, jobs: list[Job]) -> dict[str, str]:
    """key -> id of each of ``jobs`` queued or running on SLURM under its ``slurm_name``."""
    names = {slurm_name(root, j): j.key for j in jobs}
    if not names:
        return {}
    found = {}
    for line in _squeue(f"--name={','.join(names)}", "--format=%j %i").splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] in names:
            found[names[parts[0]]] = parts[1]
    return found


def _alive(cluster: str, job_id: str) -> bool:
    """Whether a job submitted by an earlier driver is still queued or running (so it is not submitted again)."""
    if cluster == "local":  # submitit's local job id is its process id
        try:
            cmdline = Path(f"/proc/{int(job_id)}/cmdline").read_bytes()
        except (OSError, ValueError):
            return False
        return b"submitit" in cmdline
    return bool(_squeue("--jobs", job_id, "--format=%T").strip())


def run_submitit(jobs: list[Job], root: Path, args: SubmititArgs, progress=None,
                 deadline: float | None = None) -> SweepResult:  # fmt: skip
    """Each job submitted once, as soon as it can run without waiting for an unrelated one: on SLURM every job
    at once, held by the scheduler until its dependencies succeed (``--dependency=afterok``); on submitit's local
    executor each job when its own dependencies are done. Which job has which scheduler id is on disk
    (``DRIVER_STATE``), so the same command after a killed driver finds its jobs queued or running and submits
    only those that are neither done nor alive. ``deadline``: the driver stops waiting then (the jobs go on; the
    same command picks them up)."""
    try:
        import submitit
    except ImportError as e:
        raise ExperimentError("--engine=submitit needs submitit: pip install 'lerobot_policy_ariel[cluster]'") from e
    res = SweepResult()
    native = args.cluster == "slurm"  # the scheduler holds a job until its dependencies succeed
    try:
        executor = submitit.AutoExecutor(folder=str(root / "submitit" / "%j"), cluster=args.cluster)
    except RuntimeError:  # submitit's own: no srun on PATH
        raise ExperimentError(_NO_SLURM) from None
    params = {"timeout_min": args.timeout_min, "cpus_per_task": args.cpus_per_task, "mem_gb": args.mem_gb,
              "name": "ariel-experiment"}  # fmt: skip
    if native:
        params.update(slurm_partition=args.partition, gpus_per_node=args.gpus_per_node)
    executor.update_parameters(**{k: v for k, v in params.items() if v is not None})
    state_path = root / DRIVER_STATE
    try:
        submitted = json.loads(state_path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        submitted = {}
    by_key = {j.key: j for j in jobs}
    live: dict[str, object] = {}  # key -> a submitit job (submitted now), or its id (an earlier driver's)
    pending = []
    for j in jobs:
        if is_done(root, j):
            res.done.append(j.key)
        elif j.key in submitted and _alive(args.cluster, submitted[j.key]):
            live[j.key] = submitted[j.key]
        else:
            pending.append(j.key)
    if native and pending:  # submitted by a driver killed before it wrote their ids down
        adopted = _queued_by_name(root, [by_key[k] for k in pending])
        for key, found in adopted.items():
            live[key] = submitted[key] = found
            pending.remove(key)
        if adopted:
            atomic_write_text(state_path, json.dumps(submitted, indent=1))

    def job_id(key: str) -> str:
        return live[key] if isinstance(live[key], str) else live[key].job_id

    while pending or live:
        for key in list(pending):
            deps = by_key[key].deps
            if any(d in res.failed or d in res.skipped for d in deps):
                pending.remove(key)
                res.skipped.append(key)
                continue
            if not all(d in res.done or (native and d in live) for d in deps):
                continue
            after = [job_id(d) for d in deps if d in live]
            if native:  # a dependency that fails cancels its dependants instead of leaving them queued forever
                extra = {"dependency": f"afterok:{':'.join(after)}", "kill-on-invalid-dep": "yes"} if after else {}
                executor.update_parameters(slurm_additional_parameters=extra, name=slurm_name(root, by_key[key]))
            live[key] = executor.submit(RunAndMark(root, by_key[key], args.cpus_per_task))
            pending.remove(key)
            submitted[key] = live[key].job_id
            state_path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(state_path, json.dumps(submitted, indent=1))
        for key in list(live):
            handle = live[key]
            if is_done(root, by_key[key]):
                res.done.append(key)
                res.ran.append(key)
            elif (handle.done() if not isinstance(handle, str) and not native
                  else not _alive(args.cluster, job_id(key))):  # fmt: skip
                if is_done(root, by_key[key]):  # its marker landed between the two looks
                    res.done.append(key)
                    res.ran.append(key)
                else:
                    res.failed[key] = str(log_path(root, by_key[key]))
            else:
                continue
            del live[key]
            if progress is not None:
                progress(key, 0 if key in res.done else 1)
        # The deadline is looked at after a pass, not before: a call always submits what can go (on a loaded
        # machine the queue's answers above can take longer than a short budget, which then submitted nothing).
        if (pending or live) and deadline is not None and time.time() >= deadline:
            res.stopped = True
            break
        if pending or live:
            time.sleep(args.poll_s)
    return res
