"""The console scripts, run for real as a user would."""

import json
import re
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
from _cli import run_cli_warm


def _run(*args, cwd=None):
    return subprocess.run(list(args), capture_output=True, text=True, timeout=600, cwd=cwd)


def _script(name):
    return str(__import__("pathlib").Path(sys.executable).with_name(name))


def test_ariel_demo_writes_a_video(tmp_path):
    out = tmp_path / "demo.gif"
    res = _run(_script("ariel-demo"), "--trials=3", "--steps=12", "--render_size=64", "--external_reset_every=2",
               f"--output={out}")  # fmt: skip
    assert res.returncode == 0, res.stderr
    frames = iio.imread(out)
    assert frames.shape == (3 * 13, 64, 64, 3)
    assert "trials succeeded, external resets: 2" in res.stdout  # before trials 0 and 2


def test_ariel_demo_bad_input(tmp_path):
    res = _run(_script("ariel-demo"), "--task=put the duck in the sink", f"--output={tmp_path / 'x.gif'}")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ariel-demo: error: unknown task 'put the duck in the sink'")
    res = _run(_script("ariel-demo"), f"--output={tmp_path / 'x.avi'}")
    assert res.returncode == 2 and "must end in .gif or .mp4" in res.stderr
    for bad, message in [("--trials=0", "--trials must be at least 1"),
                         ("--external_reset_every=0", "--external_reset_every must be at least 1"),
                         ("--reset_every=3", "unrecognized arguments: --reset_every=3"),
                         ("--steps=many", "--steps: Couldn't parse 'many' into an int")]:  # fmt: skip
        res = run_cli_warm("ariel-demo", bad)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and lines == [f"ariel-demo: error: {message}"], res.stderr


def test_every_command_lists_its_flags():
    for name, flags in [
        ("ariel-demo", ["--task", "--trials", "--steps", "--external_reset_every", "--render_size", "--seed",
                        "--output"]),
        ("ariel-collect", ["--dataset.root", "--dataset.repo_id", "--tasks", "--trajectories_per_task",
                           "--external_reset_every", "--with_images", "--align_yaw", "--next_observations",
                           "--use_videos", "--wrong_place_prob", "--seed"]),
        ("ariel-scripted-eval", ["--tasks", "--episodes", "--noise", "--seed", "--output", "--list"]),
    ]:  # fmt: skip
        res = _run(_script(name), "--help")
        assert res.returncode == 0, res.stderr
        for flag in flags:
            assert flag in res.stdout, (name, flag)


def test_ariel_scripted_eval_prints_a_table(tmp_path):
    res = _run(
        _script("ariel-scripted-eval"),
        "--tasks=duck_in_bowl,take the duck out of the bowl",
        "--episodes=2",
        "--steps=30",
        f"--output={tmp_path / 'r.json'}",
    )
    assert res.returncode == 0, res.stderr
    assert "| `duck_in_bowl` | put the duck in the bowl | forward | train |" in res.stdout
    data = json.loads((tmp_path / "r.json").read_text())
    assert set(data["results"]) == {"duck_in_bowl", "duck_out_of_bowl"}
    assert all(0.0 <= v <= 1.0 for row in data["results"].values() for v in row.values())


def test_ariel_scripted_eval_lists_tasks():
    res = _run(_script("ariel-scripted-eval"), "--list=true")
    assert res.returncode == 0
    assert "duck_out_of_bowl" in res.stdout and "test" in res.stdout


def test_a_warm_run_answers_as_a_cold_one(tmp_path):
    """The error tests' forked runs (tests/_cli.py run_cli_warm) against the same commands as a user runs them:
    a parse error, our one-line error from an exception (sys.excepthook), and a success that writes a file."""
    from _cli import run_cli

    out = tmp_path / "demo.gif"
    for name, args in [("ariel-demo", ["--steps=many"]), ("ariel-demo", [f"--output={tmp_path / 'x.avi'}"]),
                       ("ariel-experiment", ["--experiment=limited_resets", "--methods=[sac]", "--dry_run=true",
                                             f"--output_dir={tmp_path / 'o'}"]),
                       ("ariel-demo", ["--trials=1", "--steps=3", "--render_size=48", f"--output={out}"])]:  # fmt: skip
        cold, warm = run_cli(name, *args, cold=True), run_cli_warm(name, *args)
        rates = re.compile(r"\d\d:\d\d|[\d.]+\w*/s")  # a progress bar's clock and speed
        assert (warm.returncode, warm.stdout) == (cold.returncode, cold.stdout), args
        assert rates.sub("#", warm.stderr) == rates.sub("#", cold.stderr), args
    assert out.stat().st_size > 0 and cold.returncode == 0
    # an exception raised inside LeRobot's parsing, printed by our sys.excepthook: the same last line (the cold
    # run logs LeRobot's import-time lines before it, the warm server did that import once)
    args = ["--policy.path=/nowhere", "--env.type=ariel_widowx", "--env.task=duck_in_nowhere",
            f"--output_dir={tmp_path / 'eval'}"]  # fmt: skip
    cold, warm = run_cli("lerobot-eval", *args, cold=True), run_cli_warm("lerobot-eval", *args)
    last = [r.stderr.strip().splitlines()[-1] for r in (cold, warm)]
    assert cold.returncode == warm.returncode != 0 and last[0] == last[1] and "duck_in_nowhere" in last[0], last


def test_what_imports_set_in_the_environment_keeps_commands_warm():
    """Modules the tests import in-process set environment variables of their own; run_cli must not read that
    as the test changing the environment (every later command would start cold, minutes of the suite)."""
    code = (
        "import os, sys; sys.path.insert(0, 'tests'); from _cli import _comparable; before = _comparable(os.environ)\n"
        "import importlib, pkgutil, lerobot_ariel\n"
        "for m in pkgutil.walk_packages(lerobot_ariel.__path__, 'lerobot_ariel.'): importlib.import_module(m.name)\n"
        "for m in ('cv2', 'minari', 'matplotlib.pyplot', 'submitit', 'accelerate', 'sklearn.mixture', "
        "'lerobot.scripts.lerobot_train', 'lerobot.scripts.lerobot_eval', 'torch._inductor.config'):\n"
        "    importlib.import_module(m)\n"
        "after = _comparable(os.environ)\n"
        "print(sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k)))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=Path(__file__).resolve().parents[1])  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "[]", res.stdout
