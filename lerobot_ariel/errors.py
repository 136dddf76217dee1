"""The package's user-facing errors, and one line instead of a traceback for them in LeRobot's CLIs.

Every error this package raises for an input it cannot use (a dataset, a config, a task name) derives from
:class:`ArielError`; its message says what to fix. ``lerobot-train`` and ``lerobot-eval`` catch no
exceptions, so such an error would reach the user as a traceback through LeRobot's internals. Importing
``lerobot_ariel`` (LeRobot does so when it loads its plug-ins) therefore installs a ``sys.excepthook`` that
prints an ArielError as ``<prog>: error: <message>``, also when it is the cause or context of another
exception or was re-raised from a DataLoader worker. Every other exception goes to the hook that was there
before, unchanged. ``ARIEL_TRACEBACK=1`` in the environment keeps the full traceback.

Bottom-level on purpose: this module imports nothing from the package, so any module can import it.
"""

from __future__ import annotations

import os
import sys

TRACEBACK_ENV = "ARIEL_TRACEBACK"


class ArielError(ValueError):
    """An input this package cannot use; the message says what to fix."""


def find_ariel_error(exc: BaseException | None) -> ArielError | None:
    """``exc`` itself or the first ArielError in its chain of causes and contexts."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, ArielError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def one_line(exc: BaseException) -> str:
    """The error's message on one line."""
    text = str(exc)
    if "\nOriginal Traceback" in text:
        # torch re-raises a worker's exception as the same type with the worker's traceback as its
        # message; the original message is the last line, after the qualified class name.
        last = [ln for ln in text.splitlines() if ln.strip()][-1]
        head, sep, rest = last.partition(": ")
        text = rest if sep and head.endswith(type(exc).__name__) else last
    return " ".join(ln.strip() for ln in text.splitlines() if ln.strip())


def _program() -> str:
    name = os.path.basename(sys.argv[0]) if sys.argv else ""
    return "python" if name in ("", "-c", "-m") else name  # a console script's name, e.g. lerobot-train


def _wants_traceback() -> bool:
    return os.environ.get(TRACEBACK_ENV, "").strip().lower() not in ("", "0", "false", "no")


# Policy options that older checkpoints' config.json may still hold (removed: measured not to help, see
# benchmarks/RESULTS.md); draccus refuses unknown fields with a traceback.
REMOVED_POLICY_OPTIONS = ("mc_return_bound", "mc_advantage", "batch_size_per_task", "meta_batch_size")


def removed_options_hint(exc: BaseException) -> str | None:
    """What to do when a checkpoint written by an older lerobot-ariel names options that no longer exist."""
    text = str(exc)
    if "not valid for ARIELConfig" not in text:
        return None
    names = [n for n in REMOVED_POLICY_OPTIONS if f"`{n}`" in text]
    if not names:
        return None
    return (f"the policy's config.json holds options lerobot-ariel no longer has ({', '.join(names)}: measured "
            "not to help, see benchmarks/RESULTS.md): delete those keys from the checkpoint's config.json")


def _excepthook(exc_type, exc, tb) -> None:
    # Not for KeyboardInterrupt and the like, even when one arrives while handling our error.
    ours = issubclass(exc_type, Exception) and not _wants_traceback()
    err = find_ariel_error(exc) if ours else None
    message = one_line(err) if err is not None else (removed_options_hint(exc) if ours else None)
    if message is None:
        _excepthook.previous(exc_type, exc, tb)
        return
    sys.stdout.flush()  # LeRobot's log lines first, the error last
    sys.stderr.write(f"{_program()}: error: {message}\n")
    sys.stderr.flush()


_excepthook.previous = sys.__excepthook__


def install_excepthook() -> None:
    """Make uncaught ArielErrors one line (idempotent: a second import does not wrap the hook twice)."""
    if sys.excepthook is _excepthook:
        return
    _excepthook.previous = sys.excepthook
    sys.excepthook = _excepthook
