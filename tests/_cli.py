"""Running the installed console scripts as a user would, and making tiny datasets with them."""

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
        "ariel-collect", "--root", root, "--tasks", tasks, "--trajectories-per-task", trajectories, "--steps", steps,
        "--workers", workers, "--repo-id", repo_id, *extra,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    return res
