"""``--engine=submitit`` against the scheduler's own dependencies: a 3-stage sweep on submitit's local executor
where each stage-1 job releases its own dependants, a killed driver rerun with no job submitted twice, and the
SLURM command line (a fake ``sbatch``/``squeue`` on PATH) receiving every job once with ``--dependency=afterok``.
The jobs are short Python commands that log when they start and end, so the order is measured, not assumed."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("submitit")

from lerobot_ariel.experiments.engines import DRIVER_STATE, RunAndMark, SubmititArgs, run_submitit  # noqa: E402
from lerobot_ariel.experiments.plan import Job  # noqa: E402

pytestmark = pytest.mark.timeout(600)


def _job(key: str, log: Path, deps=(), until: str = "") -> Job:
    """A job that appends "<key> start <t>" and "<key> end <t>" to ``log``; in between it waits until ``until``
    (a line start in the log, e.g. "fast2 start", or an existing file), for at most 120 s."""
    code = textwrap.dedent("""
        import os, sys, time
        log, key, until = sys.argv[1:]
        w = lambda e: open(log, "a").write(f"{key} {e} {time.time()}\\n")
        w("start")
        end = time.time() + 120
        while until and time.time() < end and not (os.path.exists(until) or until in open(log).read()):
            time.sleep(0.1)
        w("end")
    """)
    return Job(key=f"runs/{key}", stage="finetune", argv=[sys.executable, "-c", code, str(log), key, until],
               deps=[f"runs/{d}" for d in deps])  # fmt: skip


def _three_stages(log: Path, slow_until: str = "fast2 start") -> list[Job]:
    """slow -> slow2 -> end and fast -> fast2 -> end; slow runs until ``slow_until`` (at most 120 s)."""
    return [_job("slow", log, until=slow_until), _job("fast", log), _job("slow2", log, ["slow"]),
            _job("fast2", log, ["fast"]), _job("end", log, ["slow2", "fast2"])]  # fmt: skip


def _events(log: Path) -> dict[tuple[str, str], list[float]]:
    out: dict[tuple[str, str], list[float]] = {}
    for line in log.read_text().splitlines():
        key, event, t = line.split()
        out.setdefault((key, event), []).append(float(t))
    return out


LOCAL = SubmititArgs(cluster="local", timeout_min=10, cpus_per_task=1, poll_s=0.3)


_DRIVER = """
import sys, pickle
from lerobot_ariel.experiments.engines import run_submitit
jobs, root, args = pickle.load(open(sys.argv[1], "rb"))
run_submitit(jobs, root, args)
"""


def test_stage_one_jobs_release_their_own_dependants_and_a_killed_driver_rerun_submits_none_twice(tmp_path):
    """A 3-stage sweep on submitit's local executor: fast -> fast2 runs to its end while the slow stage-1 job still
    runs (an engine that waits for a whole wave would hold fast2 until slow ends, and slow waits for the test).
    The driver is SIGKILLed then and the same sweep run again: slow is adopted, not submitted again, and every
    job runs once, each after its own dependencies."""
    import pickle

    log, root, go = tmp_path / "events.log", tmp_path / "sweep", tmp_path / "go"
    jobs = _three_stages(log, slow_until=str(go))  # slow runs until the test says go
    (tmp_path / "jobs.pkl").write_bytes(pickle.dumps((jobs, root, LOCAL)))
    driver = subprocess.Popen([sys.executable, "-c", _DRIVER, str(tmp_path / "jobs.pkl")])
    deadline = time.time() + 300
    while time.time() < deadline and not (log.exists() and "fast2 end" in log.read_text()):
        time.sleep(0.1)
    assert driver.poll() is None and "fast2 end" in log.read_text() and "slow end" not in log.read_text()
    before = json.loads((root / DRIVER_STATE).read_text())
    assert set(before) == {"runs/slow", "runs/fast", "runs/fast2"}  # slow2 and end wait for slow, unsubmitted
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    threading.Timer(5, go.write_text, [""]).start()  # slow ends while the new driver waits on it
    res = run_submitit(jobs, root, LOCAL)
    assert res.complete, res
    after = json.loads((root / DRIVER_STATE).read_text())
    assert {k: after[k] for k in before} == before and set(after) == {j.key for j in jobs}
    ev = _events(log)
    assert all(len(ev[(j.key[5:], e)]) == 1 for j in jobs for e in ("start", "end")), ev  # each job ran once
    assert ev[("slow2", "start")][0] >= ev[("slow", "end")][0] and ev[("fast2", "start")][0] >= ev[("fast", "end")][0]
    assert ev[("end", "start")][0] >= max(ev[("slow2", "end")][0], ev[("fast2", "end")][0])
    assert all((root / "jobs" / f"runs__{k}.json").exists() for k in ("slow", "fast", "slow2", "fast2", "end"))


_SBATCH = """#!{python}
import sys, pathlib, re
spool = pathlib.Path({spool!r})
n = len(list(spool.glob("*.sh"))) + 101
script = pathlib.Path(sys.argv[-1]).read_text()
(spool / f"{{n}}.sh").write_text(script)
print(f"Submitted batch job {{n}}")
"""
_SQUEUE = """#!{python}
import sys, pathlib
spool = pathlib.Path({spool!r})
queued = [p for p in spool.glob("*.sh") if not p.with_suffix(".gone").exists()]
if "--jobs" in sys.argv:
    if spool / (sys.argv[sys.argv.index("--jobs") + 1] + ".sh") in queued:
        print("PENDING")
else:  # --name=<a,b,...> --format=%j %i
    names = next(a for a in sys.argv if a.startswith("--name=")).split("=", 1)[1].split(",")
    for p in queued:
        name = [ln.split("=", 1)[1] for ln in p.read_text().splitlines() if ln.startswith("#SBATCH --job-name=")]
        if name and name[0] in names:
            print(name[0], p.stem)
"""


@pytest.fixture
def fake_slurm(tmp_path, monkeypatch):
    """``sbatch`` keeps each script and answers a new id; ``squeue`` calls a job queued until its ``.gone``."""
    spool, bin_dir = tmp_path / "spool", tmp_path / "bin"
    spool.mkdir()
    bin_dir.mkdir()
    for name, text in (("sbatch", _SBATCH), ("squeue", _SQUEUE), ("srun", "#!/bin/sh\nexit 1\n")):
        (bin_dir / name).write_text(textwrap.dedent(text.format(python=sys.executable, spool=str(spool))))
        (bin_dir / name).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    return spool


def _dependency(script: str) -> str | None:
    lines = [ln.split("=", 1)[1] for ln in script.splitlines() if ln.startswith("#SBATCH --dependency=")]
    return lines[0] if lines else None


def test_slurm_gets_every_job_once_with_afterok_and_a_rerun_adopts_the_queue(tmp_path, fake_slurm):
    log, root = tmp_path / "events.log", tmp_path / "sweep"
    jobs = _three_stages(log)
    args = SubmititArgs(cluster="slurm", partition="cpu", poll_s=0.2)
    res = run_submitit(jobs, root, args, deadline=time.time() + 3)  # the fake queue never runs them
    assert res.stopped and not res.failed
    ids = json.loads((root / DRIVER_STATE).read_text())
    scripts = {int(p.stem): p.read_text() for p in fake_slurm.glob("*.sh")}
    assert sorted(scripts) == sorted(int(i) for i in ids.values()) and len(scripts) == 5  # all at once, once each
    dep = {key[5:]: _dependency(scripts[int(i)]) for key, i in ids.items()}
    sid = {key[5:]: i for key, i in ids.items()}
    assert dep["slow"] is None and dep["fast"] is None
    assert dep["slow2"] == f"afterok:{sid['slow']}" and dep["fast2"] == f"afterok:{sid['fast']}"
    assert dep["end"] == f"afterok:{sid['slow2']}:{sid['fast2']}"
    assert all("#SBATCH --kill-on-invalid-dep=yes" in scripts[int(sid[k])] for k in ("slow2", "fast2", "end"))
    assert "#SBATCH --partition=cpu" in scripts[int(sid["slow"])]

    res = run_submitit(jobs, root, args, deadline=time.time() + 1)  # the driver killed, run again: all queued
    assert res.stopped and len(list(fake_slurm.glob("*.sh"))) == 5
    # "fast" left the queue without its marker (SLURM cut it): only it is submitted again, and what waits on it
    # (queued, with its old id) is left as it is
    (fake_slurm / f"{sid['fast']}.gone").write_text("")
    res = run_submitit(jobs, root, args, deadline=time.time() + 1)
    scripts = {int(p.stem): p.read_text() for p in fake_slurm.glob("*.sh")}
    assert len(scripts) == 6 and _dependency(scripts[max(scripts)]) is None
    assert json.loads((root / DRIVER_STATE).read_text())["runs/fast"] == str(max(scripts))
    # a driver killed after submitting "slow2" but before writing its id down: the rerun finds it by its job
    # name in the queue and submits nothing
    state = json.loads((root / DRIVER_STATE).read_text())
    del state["runs/slow2"]
    (root / DRIVER_STATE).write_text(json.dumps(state))
    res = run_submitit(jobs, root, args, deadline=time.time() + 1)
    assert len(list(fake_slurm.glob("*.sh"))) == 6
    assert json.loads((root / DRIVER_STATE).read_text())["runs/slow2"] == sid["slow2"]


def test_a_job_submitted_twice_runs_once(tmp_path):
    """The second copy of a job (a driver killed before it wrote the first one's id down, then rerun) waits for
    the first and finds it done."""
    log, root = tmp_path / "events.log", tmp_path / "sweep"
    job = _job("once", log, until=str(tmp_path / "go"))
    copies = [threading.Thread(target=RunAndMark(root, job, 1)) for _ in range(2)]
    for t in copies:
        t.start()
    time.sleep(1.5)
    (tmp_path / "go").write_text("")
    for t in copies:
        t.join(60)
    assert [ln.split()[1] for ln in log.read_text().splitlines()] == ["start", "end"]
    assert (root / "jobs" / "runs__once.json").exists()


def test_slurm_off_a_slurm_node_is_a_one_line_error(tmp_path, fake_slurm, monkeypatch):
    from lerobot_ariel.experiments.plan import ExperimentError

    jobs, root = _three_stages(tmp_path / "events.log"), tmp_path / "sweep"
    (root / "submitit").mkdir(parents=True)
    (root / DRIVER_STATE).write_text(json.dumps({"runs/slow": "7"}))
    bin_dir = tmp_path / "bin"
    for missing in ("squeue", "srun"):  # a rerun asks squeue about the earlier driver's jobs; submitit needs srun
        (bin_dir / missing).rename(bin_dir / f"{missing}.off")
        with pytest.raises(ExperimentError, match=r"needs SLURM's commands \(srun, sbatch, squeue\) on PATH"):
            run_submitit(jobs, root, SubmititArgs(cluster="slurm"))
        (bin_dir / f"{missing}.off").rename(bin_dir / missing)


def test_engine_flags_work_under_every_engine_or_are_refused_in_one_line(tmp_path):
    from _cli import run_cli_warm

    root = tmp_path / "out"
    for args, message in ((["--engine=submitit", "--workers=2"], "--workers is the local engine's"),
                          (["--submitit.partition=gpu"], "--submitit.* flags are for --engine=submitit")):  # fmt: skip
        res = run_cli_warm("ariel-experiment", "--experiment=limited_resets", f"--output_dir={root}", *args)
        assert res.returncode == 2 and message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
