"""One owner per arm and per run folder: an exclusive ``flock`` held for as long as the owner works.

Two processes driving one serial port interleave their packets (each sees the other's replies as garbage,
and the arm gets two streams of goals); two ``ariel-finetune`` on one output folder write one dataset.
The lock is the kernel's (``fcntl.flock``): it goes when the process goes, however it ends (a kill, a
crash), so a stale lock file never blocks the next run. The file holds the owner's pid, for the message.
"""

from __future__ import annotations

import fcntl
import os
import re
import tempfile
from pathlib import Path

from .errors import ArielError


class OwnedElsewhereError(ArielError):
    """Another process holds the arm or the run folder; the message names it and what to do."""


# per_process locks this process holds: path -> [descriptor, holders] (the kernel's lock is the process's)
_SHARED: dict[str, list[int]] = {}


class OwnerLock:
    """``with OwnerLock(path, "the arm on /dev/ttyDXL"):`` or ``acquire()`` / ``release()``.

    ``per_process``: owners within one process share the lock (a run folder that code opens twice, to read
    a finished run back); only another process is refused. Otherwise (a serial port) a second owner in the
    same process is refused too."""

    def __init__(self, path: Path, what: str, hint: str = "stop it first", per_process: bool = False):
        self.path, self.what, self.hint, self.per_process = Path(path), what, hint, per_process
        self._fd: int | None = None
        self._made_dir = False

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> OwnerLock:
        if self._fd is not None:
            return self
        key = str(self.path.resolve())
        if self.per_process and key in _SHARED:
            _SHARED[key][1] += 1
            self._fd = _SHARED[key][0]
            return self
        self._made_dir = not self.path.parent.exists()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise OwnedElsewhereError(f"another process (pid {owner}) owns {self.what}: {self.hint}") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        if self.per_process:
            _SHARED[key] = [fd, 1]
        return self

    def release(self, tidy: bool = False) -> None:
        """Drop the lock; ``tidy``: also remove the folder it made, if nothing else was written into it."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        key = str(self.path.resolve())
        if self.per_process and key in _SHARED:
            _SHARED[key][1] -= 1
            if _SHARED[key][1] > 0:
                return  # another owner in this process still works there
            del _SHARED[key]
        try:
            os.ftruncate(fd, 0)
            if tidy and self._made_dir and [p.name for p in self.path.parent.iterdir()] == [self.path.name]:
                self.path.unlink()
                self.path.parent.rmdir()
        finally:
            os.close(fd)  # closing the descriptor drops the flock

    def __del__(self):  # an owner dropped without release() frees what it held
        if getattr(self, "_fd", None) is not None:
            try:
                self.release()
            except Exception:  # noqa: BLE001 - at interpreter exit; the kernel frees the lock with the process
                pass

    def __enter__(self) -> OwnerLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def port_lock(port: str) -> OwnerLock:
    """The lock of a serial port, keyed by the device it resolves to (/dev/ttyDXL and /dev/ttyUSB0 are one)."""
    device = os.path.realpath(port)
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", device.strip("/"))
    return OwnerLock(Path(tempfile.gettempdir()) / f"lerobot_ariel-port-{name}.lock", f"the arm on {port}",
                     "stop that process (it parks the arm on Ctrl-C), then run this again")  # fmt: skip


def folder_lock(folder: Path, what: str) -> OwnerLock:
    return OwnerLock(Path(folder) / ".owner.lock", what, "wait for it to end or stop it, or choose another folder",
                     per_process=True)  # fmt: skip
