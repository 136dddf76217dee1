"""A local sweep's jobs started warm: forked, one process each, from a server that imported torch and LeRobot once.

A cold job spends 5-8 s of a 2-core machine importing torch, LeRobot and this package before its first line of
work, and a toy job or a prior-skill evaluation runs for about as long again. The local engine therefore starts
one server per sweep (``python -m lerobot_ariel.experiments.warm_start``), which imports the modules of the
sweep's commands and forks a process for each job. The job stays what ``subprocess.Popen`` gives: a process of
its own with its own session (the engine stops it with SIGINT to its group), its argv, its log on stdout and
stderr, its exit status. It dies with the server, and the server with the sweep (stdin at its end,
``PR_SET_PDEATHSIG``), so a killed sweep leaves no job running beside the one its rerun starts.

What a warm job cannot have of its own: what its modules print while they are imported (that is in the
server's log, ``logs/warm_start.log``) and its environment, fixed when the server starts (the same for every job
of a sweep). ``--warm_start=false`` starts every job as an interpreter of its own.

The same server forks the commands of ``benchmarks/kill_harness.py --warm_start`` and
``benchmarks/train_loader.py --warm_start``, and the test suite's warm runs (``tests/_cli.py``).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """On Linux, SIGKILL this process when its parent dies (even by SIGKILL)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def entry_module(argv: list[str]) -> str | None:
    """The module a job's command runs, when it can start warm: a console script installed beside this
    interpreter (ariel-*, lerobot-*) or ``python -m lerobot_ariel...``; None for anything else."""
    if len(argv) >= 3 and argv[0] == sys.executable and argv[1] == "-m":
        return argv[2] if argv[2].startswith("lerobot_ariel.") else None
    if Path(argv[0]).parent != Path(sys.executable).parent:
        return None
    from importlib.metadata import entry_points

    scripts = entry_points(group="console_scripts", name=Path(argv[0]).name)
    return next((ep.module for ep in scripts), None)


def preload_for(argvs) -> list[str]:
    """What the server imports for these commands: each console script's module; for ``-m`` jobs only the package
    (runpy runs the module itself afresh, and warns when it was imported before)."""
    modules = {"lerobot_ariel"}
    for argv in argvs:
        module = entry_module(argv)
        if module and argv[1:2] != ["-m"]:
            modules.add(module)
    return sorted(modules)


class WarmStartError(RuntimeError):
    """The server is gone; the engine starts what is left cold."""


class WarmStarter:
    """The sweep's side of the server: ``start(argv, log)`` gives a ``WarmJob`` once the job leads its own
    process group."""

    def __init__(self, modules: list[str], env: dict, log: Path):
        log.parent.mkdir(parents=True, exist_ok=True)
        reply_r, reply_w = os.pipe()
        with open(log, "a") as fh:
            self.proc = subprocess.Popen([sys.executable, "-m", __name__, str(reply_w), *modules],
                                         stdin=subprocess.PIPE, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                         pass_fds=(reply_w,), start_new_session=True,
                                         preexec_fn=die_with_parent)  # fmt: skip
        os.close(reply_w)
        self._replies, self._buf = reply_r, b""
        self.started: list[int] = []
        self.exits: dict[int, int] = {}
        self.dead = False

    def start(self, argv: list[str], log: Path, stderr: Path | None = None, stdin: Path | None = None,
              cwd: Path | None = None) -> WarmJob:  # fmt: skip
        """``argv``: a console script of this interpreter's (its full path), ``[sys.executable, "-m", module, ...]``
        or ``[path/to/script.py, ...]`` (run as ``python script.py`` runs it). Its stdout goes to the file ``log``,
        its stderr there too unless ``stderr``; stdin is the file ``stdin`` or /dev/null; it runs in ``cwd``,
        else where the server does."""
        if self.dead:
            raise WarmStartError("the warm-start server has ended")
        request = {"argv": [str(a) for a in argv], "log": str(log), "stderr": stderr and str(stderr),
                   "stdin": stdin and str(stdin), "cwd": cwd and str(cwd)}  # fmt: skip
        try:
            self.proc.stdin.write(json.dumps(request).encode() + b"\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self.dead = True
            raise WarmStartError("the warm-start server has ended") from None
        while not self.started:  # the first waits for the server's imports
            if self.dead:
                raise WarmStartError("the warm-start server ended before it started a job")
            self.pump(1.0)
        return WarmJob(self, self.started.pop(0), argv)

    def run(self, argv: list[str], timeout: float | None = None, stdin: str | None = None,
            cwd: Path | None = None) -> subprocess.CompletedProcess:  # fmt: skip
        """``subprocess.run(argv, capture_output=True, text=True, ...)`` for a warm job; on ``timeout`` its
        process group is killed and ``subprocess.TimeoutExpired`` raised."""
        import tempfile

        with tempfile.TemporaryDirectory(prefix="ariel-warm-") as tmp:
            out, err, inp = (Path(tmp) / name for name in ("out", "err", "in"))
            if stdin is not None:
                inp.write_text(stdin)
            job = self.start(argv, out, stderr=err, stdin=inp if stdin is not None else None, cwd=cwd)
            try:
                job.wait(timeout)
            except subprocess.TimeoutExpired:
                job.kill()
                raise
            read = lambda p: p.read_text(errors="replace") if p.exists() else ""  # noqa: E731
            return subprocess.CompletedProcess(argv, job.returncode, read(out), read(err))

    def pump(self, timeout: float) -> None:
        """Read what the server has said (``started PID``, ``exit PID CODE``), waiting up to ``timeout``."""
        if self.dead:
            return
        if not select.select([self._replies], [], [], timeout)[0]:
            return
        chunk = os.read(self._replies, 65536)
        if not chunk:
            self.dead = True
            return
        self._buf += chunk
        *lines, self._buf = self._buf.split(b"\n")
        for line in lines:
            word, *rest = line.decode().split()
            if word == "started":
                self.started.append(int(rest[0]))
            elif word == "exit":
                self.exits[int(rest[0])] = int(rest[1])

    def close(self) -> None:
        """The server ends at its stdin's end; a job still running then dies with it."""
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._replies)


class WarmJob:
    """The part of ``subprocess.Popen`` the engine uses: ``pid`` (its process group), ``poll``, ``wait``."""

    def __init__(self, starter: WarmStarter, pid: int, argv: list[str]):
        self.starter, self.pid, self.args = starter, pid, argv
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.starter.pump(0)
            code = self.starter.exits.pop(self.pid, None)
            if code is None and self.starter.dead:
                code = -signal.SIGKILL  # it died with the server (PR_SET_PDEATHSIG)
            self.returncode = code
        return self.returncode

    def send_signal(self, sig: int) -> None:
        """To the job's process alone, as ``Popen.send_signal`` (the engine signals its group)."""
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        """SIGKILL its process group, and wait for it."""
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.wait()

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(self.args, timeout)
            self.starter.pump(0.2)
        return self.returncode


# ---- the server's side ----------------------------------------------------------------------------------------


def _serve(reply_fd: int, modules: list[str]) -> None:
    import importlib

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep stops its jobs itself; a terminal's Ctrl-C is its
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception as e:  # the job that needs it fails at its own import, in its own log
            print(f"warm_start: importing {name} failed: {e}", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    replies = os.fdopen(reply_fd, "w", buffering=1)
    children: set[int] = set()
    buf = b""
    while True:
        if select.select([0], [], [], 0.2)[0]:
            chunk = os.read(0, 65536)
            if not chunk:  # the sweep ended, or died: its jobs still running die with this process
                return
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                pid = _fork_job(json.loads(line), reply_fd)
                children.add(pid)
                replies.write(f"started {pid}\n")
        for pid in list(children):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                children.discard(pid)
                replies.write(f"exit {pid} {os.waitstatus_to_exitcode(status)}\n")


def _fork_job(request: dict, reply_fd: int) -> int:
    import warnings

    server = os.getpid()
    ready_r, ready_w = os.pipe()
    with warnings.catch_warnings():
        # The only other threads here are native pools started at import (OpenBLAS's, OpenCV's, jemalloc's
        # background thread), idle and with fork handlers of their own; no Python thread runs (_serve starts none).
        warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.close(ready_r)
            os.close(reply_fd)
            os.setsid()  # before the sweep learns its pid: a SIGINT to its group must find the group
            die_with_parent()
            argv = request["argv"]
            _name_process(Path(argv[0]).name if argv[1:2] != ["-m"] else argv[2].rsplit(".", 1)[-1])
            _redirect(request)  # before the sweep learns the pid: its log exists then, and no SIGINT it sends is
            signal.signal(signal.SIGINT, signal.default_int_handler)  # ignored (the server ignores them)
            os.write(ready_w, b"1")
            os.close(ready_w)
            if os.getppid() != server:  # the server died before PDEATHSIG was set
                os._exit(1)
            _run_job(request)
        except KeyboardInterrupt:  # a Ctrl-C before the job's own code ran: it ends as an interpreter does on one
            code = 130
        except Exception:  # its log or folder could not be opened: said in its stderr, or else the server's log
            import traceback

            traceback.print_exc()
        finally:
            os._exit(code)
    os.close(ready_w)
    os.read(ready_r, 1)
    os.close(ready_r)
    return pid


def _name_process(name: str) -> None:
    """What top and ps -o comm show for the job (its argv stays the server's)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(15, name.encode()[:15])  # PR_SET_NAME


def _redirect(request: dict) -> None:
    """The job's stdout, stderr, stdin and folder, as the request asks."""

    def redirect(target: int, path: str, flags: int) -> None:
        fd = os.open(path, flags, 0o644)
        os.dup2(fd, target)
        os.close(fd)

    out = os.O_WRONLY | os.O_APPEND | os.O_CREAT
    redirect(1, request["log"], out)
    if request.get("stderr"):
        redirect(2, request["stderr"], out)
    else:
        os.dup2(1, 2)
    redirect(0, request.get("stdin") or os.devnull, os.O_RDONLY)
    if request.get("cwd"):
        os.chdir(request["cwd"])


def _run_job(request: dict) -> None:
    """In the forked job: what ``python <script> args`` would do from here on, then exit as the interpreter does."""
    import atexit
    import random
    import threading

    argv = request["argv"]
    random.seed()  # a fresh process's entropy, not the server's state shared by every job
    if "numpy" in sys.modules:
        sys.modules["numpy"].random.seed()
    try:
        code = _main(argv)
    except SystemExit as e:
        code = e.code
    except BaseException as e:  # uncaught: what the interpreter prints (sys.excepthook: ours is one line)
        sys.excepthook(type(e), e, e.__traceback__)
        code = 130 if isinstance(e, KeyboardInterrupt) else 1
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    for thread in threading.enumerate():  # an interpreter waits for its non-daemon threads, then runs atexit
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code & 0xFF)


def _main(argv: list[str]):
    if argv[0].endswith(".py"):  # as `python path/to/script.py args` runs it: its folder first on sys.path
        import runpy

        sys.argv = list(argv)
        sys.path.insert(0, str(Path(argv[0]).resolve().parent))
        runpy.run_path(argv[0], run_name="__main__")
        return 0
    if argv[1:2] == ["-m"]:
        import runpy

        sys.argv = [argv[0], *argv[3:]]
        runpy.run_module(argv[2], run_name="__main__", alter_sys=True)
        return 0
    from importlib.metadata import entry_points

    (script,) = entry_points(group="console_scripts", name=Path(argv[0]).name)
    sys.argv = list(argv)
    return script.load()()


if __name__ == "__main__":
    _serve(int(sys.argv[1]), sys.argv[2:])
