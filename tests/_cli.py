"""Running the installed console scripts as a user would, and making tiny datasets with them."""

import re
import subprocess
import sys
from pathlib import Path


def run_cli(name: str, *args, stdin: str | None = None, env: dict | None = None, timeout: int = 900):
    exe = str(Path(sys.executable).with_name(name))
    return subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=timeout, input=stdin, env=env)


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
