"""Running the installed console scripts as a user would, and making tiny datasets with them."""

import contextlib
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path


def run_cli(name: str, *args, stdin: str | None = None, env: dict | None = None, timeout: int = 900,
            cwd: str | Path | None = None, cold: bool = False) -> subprocess.CompletedProcess:  # fmt: skip
    """The installed console script ``name`` run as a process of its own. Forked warm (``run_cli_warm``) unless
    ``cold``, or an environment other than the warm server's is asked for (``env``, or os.environ changed since
    the server started: what a command reads at import must see it). A cold run is what a user's shell starts:
    the tests that compare with one or check what a command prints at import ask for it (``cold=True``, or
    an environment of their own as tests/test_clean_output.py does)."""
    if not cold and env is None and _warm_env_is(os.environ):
        return run_cli_warm(name, *args, stdin=stdin, timeout=timeout, cwd=cwd)
    exe = str(Path(sys.executable).with_name(name))
    return subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=timeout, input=stdin,
                          env=env, cwd=cwd)  # fmt: skip


_WARM_ENV: dict | None = None  # os.environ when the warm server started (it keeps that environment)


# Set by pytest at every test, and as modules are imported (cv2, torch's inductor, pygame, OpenMP, our quiet.py
# for SVT-AV1): the test process imports more of them as the session goes on, which must not send every later
# command to a cold start (it did: most runs of the later test files were cold). A command gets these anyway.
_NOT_THE_TESTS = {"PYTEST_CURRENT_TEST", "LD_LIBRARY_PATH", "TORCHINDUCTOR_CACHE_DIR", "PYGAME_HIDE_SUPPORT_PROMPT",
                  "KMP_INIT_AT_FORK", "KMP_DUPLICATE_LIB_OK", "SVT_LOG"}  # fmt: skip


def _comparable(environ) -> dict:
    return {k: v for k, v in environ.items() if k not in _NOT_THE_TESTS}


def _warm_env_is(environ) -> bool:
    return _WARM_ENV is None or _comparable(environ) == _WARM_ENV


def run_cli_group(name: str, *args, env: dict | None = None, timeout: int = 900) -> subprocess.CompletedProcess:
    """``run_cli`` for a launcher that starts processes of its own (accelerate launch, torchrun). torchrun starts
    each rank in a session of its own (torch.distributed.elastic's subprocess handler: start_new_session=True),
    and a rank whose launcher died belongs to init, so neither the process group nor the process tree finds them
    all. Every process the launcher starts inherits a tag in its environment: on a timeout, and after the launcher
    exits, each process carrying it is killed, so no rank outlives the test or holds its pipes open."""
    import uuid

    import psutil

    tag = uuid.uuid4().hex
    exe = str(Path(sys.executable).with_name(name))
    proc = subprocess.Popen([exe, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**(os.environ if env is None else env), "ARIEL_TEST_LAUNCH": tag},
                            start_new_session=True)  # fmt: skip

    def kill_tagged() -> None:
        for p in psutil.process_iter():
            # a process that ended meanwhile, or one whose environment is not ours to read, is not the launcher's
            with contextlib.suppress(psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                if p.environ().get("ARIEL_TEST_LAUNCH") == tag:
                    p.kill()

    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_tagged()
        out, err = proc.communicate()
        raise AssertionError(f"{name} ran past {timeout} s; it and every process it started were killed:\n"
                             f"{err[-3000:]}") from None  # fmt: skip
    finally:
        kill_tagged()  # a rank left behind by a launcher that exited
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def free_port() -> int:
    """A TCP port free now, for a rendezvous that must know it in advance (port 0 leaves each rank to learn the
    one the launcher picked)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# Modules a warm process has imported before it forks: `import lerobot_ariel` alone (torch, LeRobot's configs)
# is ~8 s of a 2-core machine's time, paid again by every cold command.
_WARM_MODULES = [
    "lerobot_ariel", "lerobot_ariel.scripts.ariel_collect", "lerobot_ariel.scripts.ariel_demo", "lerobot_ariel.scripts.ariel_experiment",
    "lerobot_ariel.scripts.ariel_finetune", "lerobot_ariel.scripts.ariel_scripted_eval", "lerobot_ariel.dataset_tools.cli",
    "lerobot.scripts.lerobot_train", "lerobot.scripts.lerobot_eval",
]  # fmt: skip


_STARTER = None  # this test process's warm server (lerobot_ariel/experiments/warm_start.py), started at first use


def run_cli_warm(name: str, *args, stdin: str | None = None, timeout: int = 600,
                 cwd: str | Path | None = None) -> subprocess.CompletedProcess:  # fmt: skip
    """``run_cli`` for the many short runs of error tests: the command still runs in a process of its own (its
    exit status, stdout, stderr, its own module state), forked from a server that has imported the package
    once: the local engine's warm starts, which the sweeps' jobs use too. What happens at import, warnings
    included, is not seen here: every command has cold runs in its other tests. The server's environment is
    the test process's when it started: a test that changes it uses run_cli."""
    global _STARTER, _WARM_ENV
    from lerobot_ariel.experiments.warm_start import WarmStarter

    if _STARTER is None or _STARTER.dead:
        import atexit
        import shutil

        _WARM_ENV = _comparable(os.environ)
        home = tempfile.mkdtemp(prefix="ariel-warm-server-")
        atexit.register(shutil.rmtree, home, ignore_errors=True)  # after the close below (atexit runs LIFO)
        _STARTER = WarmStarter(_WARM_MODULES, dict(os.environ), Path(home) / "server.log")
        atexit.register(_STARTER.close)
    argv = [name if name.endswith(".py") else str(Path(sys.executable).with_name(name)), *map(str, args)]
    res = _STARTER.run(argv, timeout=timeout, stdin=stdin, cwd=cwd)
    return subprocess.CompletedProcess([name, *args], res.returncode, res.stdout, res.stderr)


def run_script_warm(path: str | Path, *args, timeout: int = 600) -> subprocess.CompletedProcess:
    """``python path args`` forked from the warm server (``run_cli_warm``): for the benchmark and learning
    scripts, whose tests check what they print, not what importing torch prints. The commands a script starts
    are its own processes, cold."""
    return run_cli_warm(str(Path(path).resolve()), *args, timeout=timeout)


def collect_tiny(
    root: Path, tasks: str, trajectories: int, steps: int, repo_id: str = "local/tiny", workers: int = 1, *extra
):
    """A small ariel-collect dataset at ``root``; fails the test with ariel-collect's stderr if it cannot."""
    res = run_cli(
        "ariel-collect", f"--dataset.root={root}", f"--tasks={tasks}", f"--trajectories_per_task={trajectories}",
        f"--steps={steps}", f"--workers={workers}", f"--dataset.repo_id={repo_id}", *extra,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    return res


# torchcodec prints tracebacks of its own when it cannot load FFmpeg's libraries, at every LeRobot import:
# a matter of the machine, not of the command under test.
_TORCHCODEC_NOISE = re.compile(
    r"\[start of libtorchcodec loading traceback\].*?\[end of libtorchcodec loading traceback\]", re.S
)


def without_torchcodec_noise(text: str) -> str:
    return _TORCHCODEC_NOISE.sub("", text)


_PROGRESS_BAR = re.compile(r"\d+%\|")  # a tqdm bar, redrawn when the process ends
_TERMINAL_CONTROL = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")  # and the cursor moves of nested bars


def _is_progress(line: str) -> bool:
    rest = _TERMINAL_CONTROL.sub("", line).strip()
    return not rest or bool(_PROGRESS_BAR.search(rest))


def assert_one_line_error(res, prog: str, message: str) -> str:
    """A failed command whose own error is one line, ``<prog>: error: ...`` containing ``message``, with no
    traceback; LeRobot's log lines may come before it, and only progress bars after it. Returns the line."""
    err = without_torchcodec_noise(res.stderr)
    assert res.returncode != 0, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [i for i, ln in enumerate(lines) if ": error: " in ln]
    assert len(errors) == 1, lines[-5:]
    line = lines[errors[0]]
    assert line.startswith(f"{prog}: error: ") and message in line, line
    assert all(_is_progress(ln) for ln in lines[errors[0] + 1 :]), lines[errors[0] :]
    return line


def tree_state(root: Path) -> dict:
    """Every file under ``root`` with its size and modification time: equal before and after = untouched."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*") if p.is_file()}
