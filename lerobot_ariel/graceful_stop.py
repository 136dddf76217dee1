"""Ctrl-C and SIGTERM on a robot run: finish the bounded step, park the arm, then stop; a second Ctrl-C is the
emergency stop.

Python's default Ctrl-C raises ``KeyboardInterrupt`` wherever the main thread is, also halfway through a bus
packet or a move; a supervisor's SIGTERM kills the process outright, torque on or off as it happens. While a
``GracefulStop`` is installed, the first of them only asks to stop: the robot's trial env acts on it after the
step that is running (``check``), so the arm stops between bounded steps, and closing the run then parks it
and switches its torque off. A person's prompt (the end-of-trial label, the scene reset) is interrupted at
once, since nothing moves then. The second signal raises ``EmergencyStop`` at once: the torque goes off where
the arm is, without parking.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager


class StopRequested(KeyboardInterrupt):
    """A Ctrl-C or SIGTERM, acted on at a step boundary: the run ends as a Ctrl-C ends it, and resumes."""


class EmergencyStop(KeyboardInterrupt):
    """A second Ctrl-C (or SIGTERM) while stopping: torque off where the arm is."""


_active: GracefulStop | None = None


class GracefulStop:
    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, announce: Callable[[str], None] = print):
        self.announce = announce
        self.requested: str | None = None  # the signal's name, once one came
        self.emergency = False
        self._interruptible = False
        self._previous: dict = {}

    def __enter__(self) -> GracefulStop:
        global _active
        if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        _active = self
        return self

    def __exit__(self, *exc) -> None:
        global _active
        for sig, handler in self._previous.items():
            # once stopping, the run is over (arm parked or stopped, data written): a further signal while the
            # process exits ends it at once, without a traceback from wherever the interpreter is shutting down
            signal.signal(sig, _exit_at_once if self.requested else handler)
        self._previous.clear()
        _active = None

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.requested is None:
            self.requested = name
            if self._interruptible:
                raise StopRequested(name)
            self.announce(
                f"[ariel-finetune] {name}: stopping after this step, then parking the arm "
                "(again: emergency stop, torque off where the arm is)"
            )
            return
        self.emergency = True
        raise EmergencyStop(name)

    def check(self) -> None:
        if self.requested is not None:
            raise StopRequested(self.requested)

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """A prompt to a person: the first signal interrupts it at once."""
        self.check()
        self._interruptible = True
        try:
            yield
        finally:
            self._interruptible = False


def _exit_at_once(signum, frame) -> None:
    os._exit(128 + signum)


def active() -> GracefulStop | None:
    return _active


def check() -> None:
    """Raise StopRequested if an installed GracefulStop was asked to stop (else nothing)."""
    if _active is not None:
        _active.check()


@contextmanager
def interruptible() -> Iterator[None]:
    if _active is None:
        yield
    else:
        with _active.interruptible():
            yield
