"""``ariel-experiment``: the paper's experiments, methods x targets x seeds, from one command.

    ariel-experiment --experiment=limited_resets                       # CPU budget, local processes
    ariel-experiment --experiment=all --max_hours=2 --workers=2        # a 2-hour piece of every experiment
    ariel-experiment --experiment=sample_efficiency --scale=gpu --engine=submitit --submitit.partition=gpu
    ariel-experiment --experiment=limited_resets --report_only=true    # tables and plots of what has finished

Experiments are YAML files in ``configs/experiments/`` (or a path of yours); ``--scale`` picks their
settings from ``scales.yaml`` (cpu: state-based, sized for a 2-core machine; gpu: the paper's image-based
settings; toy: seconds, for tests). Every job is a stock command line (ariel-collect, lerobot-train,
ariel-finetune, ...) with its own folder under ``--output_dir``; run the same command again, on this
machine or another with the folder, and the sweep goes on where it stopped. The report,
``<output_dir>/reports/<experiment>.md`` with its plots, is written at the end of every call.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..cli_common import UsageError, run
from ..experiments.engines import SubmititArgs, is_done, log_path, run_local, run_submitit
from ..experiments.plan import ExperimentError, Planner, available, load_experiment, load_scale
from ..experiments.report import write_report

PROG = "ariel-experiment"
ENGINES = ("local", "submitit")


@dataclass
class ExperimentConfig:
    # a name in configs/experiments (limited_resets, sample_efficiency, generalization, backward_controller,
    # transfer_with_demos), several comma-separated, "all", or a YAML file of yours
    experiment: str = "limited_resets"
    scale: str = "cpu"  # cpu | gpu | toy (configs/experiments/scales.yaml), or a key of --scales_file
    scales_file: Path | None = None  # your own scales (the format of configs/experiments/scales.yaml)
    output_dir: Path = Path("outputs/experiments")  # the sweep folder: jobs, logs, reports
    engine: str = "local"  # local: processes on this machine; submitit: a SLURM cluster (see --submitit.*)
    workers: int = 1  # local jobs at a time (each gets cores / workers threads); under submitit the scheduler's
    # stop launching jobs after this, and interrupt running ones (they resume); under submitit the driver stops
    # waiting then, and its queued and running jobs go on (the same command picks them up)
    max_hours: float | None = None
    seeds: list[int] | None = None  # instead of the experiments' seeds
    targets: list[str] | None = None  # instead of the experiments' targets (your own tasks, say)
    # your own objects, containers and pairs (the format of configs/tasks.yaml, extending the bundled registry):
    # given to every collection (--registry) and fine-tuning (--env.registry) of the sweep
    registry: Path | None = None
    methods: list[str] | None = None  # only these methods of each experiment
    report_only: bool = False  # write the reports of what has finished, run nothing
    dry_run: bool = False  # list the jobs and their state, run nothing
    # local engine (Linux): fork each job of our commands from one process that imported torch and LeRobot once,
    # 5-8 s sooner per job (lerobot_ariel/experiments/warm_start.py); false: each job an interpreter of its own.
    # Unset means true on the local engine; submitit starts every job on its node as a process of its own.
    warm_start: bool | None = None
    submitit: SubmititArgs = field(default_factory=SubmititArgs)

    def validate(self) -> None:
        if self.engine not in ENGINES:
            raise UsageError(f"--engine must be one of {ENGINES}, got {self.engine!r}")
        if self.workers < 1:
            raise UsageError("--workers must be at least 1")
        if self.max_hours is not None and self.max_hours <= 0:
            raise UsageError("--max_hours must be positive")
        if self.engine == "submitit" and self.workers != 1:
            raise UsageError("--workers is the local engine's: under --engine=submitit the scheduler runs every job "
                             "whose dependencies are done (give each fewer resources with --submitit.*)")  # fmt: skip
        if self.engine == "submitit" and self.warm_start:
            raise UsageError("--warm_start is the local engine's: under --engine=submitit each job starts on its node "
                             "as a process of its own; drop the flag")  # fmt: skip
        if self.engine == "local" and self.submitit != SubmititArgs():
            raise UsageError("--submitit.* flags are for --engine=submitit: add it, or drop them")


def _specs(cfg: ExperimentConfig):
    names = available() if cfg.experiment == "all" else [n.strip() for n in cfg.experiment.split(",") if n.strip()]
    specs = []
    for name in names:
        spec = load_experiment(name, cfg.registry)
        if cfg.seeds:
            spec.seeds = list(cfg.seeds)
        if cfg.targets:
            spec.targets = list(cfg.targets)
        if cfg.methods:
            unknown = [m for m in cfg.methods if m not in spec.methods and len(names) == 1]
            if unknown:
                raise UsageError(f"{spec.name} has no method {unknown[0]!r}: it has {', '.join(spec.methods)}")
            spec.methods = {k: v for k, v in spec.methods.items() if k in cfg.methods}
        if spec.methods:
            specs.append(spec)
    return specs


def experiment_command(cfg: ExperimentConfig) -> int:
    cfg.validate()
    scale = load_scale(cfg.scale, cfg.scales_file)
    root = cfg.output_dir.resolve()
    planner = Planner(root, scale, cfg.scale, cfg.registry)
    specs = _specs(cfg)
    plans = {s.name: planner.plan(s) for s in specs}
    jobs = planner.closure([j for p in plans.values() for j in p])
    done = sum(is_done(root, j) for j in jobs)
    print(f"{PROG}: {', '.join(plans)} at scale {cfg.scale}: {len(jobs)} jobs, {done} done; folder {root}", flush=True)
    if cfg.dry_run:
        for j in jobs:
            print(f"  [{'done' if is_done(root, j) else '    '}] {j.key}")
        return 0
    result = None
    if not cfg.report_only:
        got = _Got()
        try:
            with _sigterm_as_ctrl_c(got):
                result = _run(cfg, jobs, root, done)
        except KeyboardInterrupt:  # run_local has stopped its jobs already; each resumes from its folder
            what = "the submitted jobs go on" if cfg.engine == "submitit" else "the running jobs were stopped"
            how = "stopped by SIGTERM" if got.sigterm else "interrupted"
            print(f"\n{PROG}: {how}; {what}: run the same command again to go on", file=sys.stderr)
            return 143 if got.sigterm else 130
    for spec in specs:
        print(f"report: {write_report(spec, plans[spec.name], root, cfg.scale)}")
    if result is None:
        return 0
    for key, log in result.failed.items():
        print(f"{PROG}: job {key} failed; its log: {log}", file=sys.stderr)
    if result.skipped:
        print(f"{PROG}: {len(result.skipped)} jobs not run because a job they need failed", file=sys.stderr)
    if result.stopped:
        what = "; the submitted jobs go on" if cfg.engine == "submitit" else ""
        print(f"{PROG}: stopped at the time budget ({cfg.max_hours} h){what}; run the same command again to go on")
        return 3
    return 1 if result.failed else 0


class _Got:
    sigterm = False


@contextlib.contextmanager
def _sigterm_as_ctrl_c(got: _Got):
    """A SIGTERM (``kill``, a scheduler's time limit) stops the sweep as Ctrl-C does: its jobs are interrupted
    (ariel-finetune saves its trials) and it says how to go on. Python's default for SIGTERM ends the driver at
    once, without a word, and its jobs are SIGKILLed with it."""

    def handler(signum, frame):
        got.sigterm = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(cfg: ExperimentConfig, jobs, root: Path, done: int):
    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), initial=done, desc=PROG, unit="job")

    def progress(key: str, rc: int) -> None:
        bar.update(1)
        bar.set_postfix_str(key.split("/")[-1][:40] + ("" if rc == 0 else " FAILED"))

    try:
        deadline = time.time() + cfg.max_hours * 3600 if cfg.max_hours else None
        if cfg.engine == "submitit":
            return run_submitit(jobs, root, cfg.submitit, progress, deadline)
        return run_local(jobs, root, cfg.workers, deadline, progress, warm_start=cfg.warm_start is not False)
    finally:
        bar.close()


def main(argv: list[str] | None = None) -> int:
    return run(PROG, ExperimentConfig, experiment_command, argv, __doc__, errors=(ExperimentError,))


__all__ = ["ExperimentConfig", "log_path", "main"]

if __name__ == "__main__":
    sys.exit(main())
