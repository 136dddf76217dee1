"""The local engine's warm starts (lerobot_ariel/experiments/warm_start.py): a forked job behaves as the process
``subprocess.Popen`` would give (argv, log, exit status, Ctrl-C to its group, an interpreter's exit), and no job
outlives a killed sweep. The sweeps of tests/test_ariel_experiment.py run their jobs this way end to end."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from lerobot_ariel.experiments.warm_start import WarmStarter, entry_module, preload_for

# A job of the tests' own, run as `python -m ariel_probe MODE`: the server finds it on PYTHONPATH.
PROBE = '''
import os, random, sys, threading, time
import numpy as np

mode = sys.argv[1]
print("argv", sys.argv[1:], "random", random.random(), np.random.rand(), flush=True)
if mode == "exit3":
    sys.exit(3)
if mode == "raise":
    raise ValueError("what a job that fails prints")
if mode == "thread":  # an interpreter waits for a non-daemon thread before it exits
    threading.Thread(target=lambda: (time.sleep(0.5), open(sys.argv[2], "w").write("done"))).start()
if mode == "sleep":
    try:
        time.sleep(120)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(130)
'''


@pytest.fixture(scope="module")
def starter(tmp_path_factory):
    home = tmp_path_factory.mktemp("probe")
    (home / "ariel_probe.py").write_text(textwrap.dedent(PROBE))
    env = dict(os.environ, PYTHONPATH=str(home))
    s = WarmStarter(["numpy"], env, home / "logs" / "warm_start.log")
    yield s, home
    s.close()


def _probe(*args):
    return [sys.executable, "-m", "ariel_probe", *map(str, args)]


def test_which_commands_start_warm():
    bin_dir = Path(sys.executable).parent
    assert entry_module([str(bin_dir / "ariel-finetune"), "--x=1"]) == "lerobot_ariel.scripts.ariel_finetune"
    assert entry_module([str(bin_dir / "lerobot-train")]) == "lerobot.scripts.lerobot_train"
    assert entry_module([sys.executable, "-m", "lerobot_ariel.experiments.prior_skills"]) is not None
    assert entry_module([sys.executable, "-m", "json.tool"]) is None  # not ours: started cold
    assert entry_module(["/usr/bin/env", "true"]) is None
    # a -m job's module is run afresh by runpy (which warns when it was imported before): only its package
    assert preload_for([[sys.executable, "-m", "lerobot_ariel.experiments.prior_skills"]]) == ["lerobot_ariel"]


def test_a_warm_job_has_its_own_argv_log_status_and_random_state(starter, tmp_path):
    s, _ = starter
    runs = {}
    for mode in ("ok", "ok", "exit3", "raise"):
        log = tmp_path / f"{mode}-{len(runs)}.log"
        job = s.start(_probe(mode), log)
        runs[len(runs)] = (mode, job, log)
    for mode, job, log in runs.values():
        code = job.wait(60)
        text = log.read_text()
        assert code == {"ok": 0, "exit3": 3, "raise": 1}[mode], (mode, code, text)
        assert f"argv ['{mode}']" in text, text
        if mode == "raise":  # the interpreter's own report of an uncaught exception
            assert "Traceback" in text and "ValueError: what a job that fails prints" in text, text
    # two jobs forked from one server draw their own random numbers, as two fresh processes do
    first, second = (runs[i][2].read_text().split("random")[1] for i in (0, 1))
    assert first != second


def test_a_warm_job_ends_as_an_interpreter_does(starter, tmp_path):
    s, _ = starter
    out = tmp_path / "thread.txt"
    job = s.start(_probe("thread", out), tmp_path / "thread.log")
    assert job.wait(60) == 0 and out.read_text() == "done"


def test_sigint_to_the_jobs_group_is_its_ctrl_c(starter, tmp_path):
    s, _ = starter
    log = tmp_path / "sleep.log"
    job = s.start(_probe("sleep"), log)
    assert os.getpgid(job.pid) == job.pid  # its own group, before start() returned
    deadline = time.time() + 60
    while "argv" not in log.read_text() and time.time() < deadline:
        time.sleep(0.05)
    with pytest.raises(subprocess.TimeoutExpired):
        job.wait(0.2)
    os.killpg(job.pid, signal.SIGINT)
    assert job.wait(30) == 130 and "interrupted" in log.read_text()


_DRIVER = """
import os, sys, time
from pathlib import Path
from lerobot_ariel.experiments.warm_start import WarmStarter
home = Path(sys.argv[1])
s = WarmStarter(["numpy"], dict(os.environ, PYTHONPATH=str(home)), home / "driver.log")
job = s.start([sys.executable, "-m", "ariel_probe", "sleep"], home / "job.log")
print(s.proc.pid, job.pid, flush=True)
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie waits for its parent to read its status: it runs nothing
        return fh.read().rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_sweep_leaves_no_job_running(starter):
    _, home = starter
    driver = subprocess.Popen([sys.executable, "-c", _DRIVER, str(home)], stdout=subprocess.PIPE, text=True)
    server, job = map(int, driver.stdout.readline().split())
    assert _alive(server) and _alive(job)
    driver.kill()
    driver.wait()
    deadline = time.time() + 30
    while (_alive(server) or _alive(job)) and time.time() < deadline:
        time.sleep(0.1)
    assert not _alive(job) and not _alive(server)


SCRIPT = """
import os, sys
print("out", sys.argv[1:], os.getcwd(), sys.path[0], flush=True)
print("err", sys.stdin.read().strip(), file=sys.stderr)
sys.exit(int(sys.argv[1]))
"""


def test_run_answers_as_subprocess_run_for_a_script(starter, tmp_path):
    """What tests/_cli.py and the benchmarks' --warm_start use: a ``.py`` run as ``python script.py`` runs it
    (its folder first on sys.path), stdout and stderr apart, stdin, cwd, status; a timeout kills the job."""
    s, _ = starter
    script = tmp_path / "bin" / "script.py"
    script.parent.mkdir()
    script.write_text(SCRIPT)
    res = s.run([str(script), "4"], timeout=60, stdin="what was typed\n", cwd=tmp_path)
    assert res.returncode == 4, res
    assert res.stdout == f"out ['4'] {tmp_path} {script.parent}\n", res.stdout
    assert res.stderr == "err what was typed\n", res.stderr
    start = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired):
        s.run(_probe("sleep"), timeout=1)
    assert time.monotonic() - start < 30


def test_a_sigint_right_after_start_is_not_ignored(starter, tmp_path):
    """The server ignores SIGINT; a job has its Ctrl-C back before the sweep learns its pid."""
    s, _ = starter
    for i in range(3):
        job = s.start(_probe("sleep"), tmp_path / f"early{i}.log")
        os.killpg(job.pid, signal.SIGINT)
        assert job.wait(30) == 130, (tmp_path / f"early{i}.log").read_text()
