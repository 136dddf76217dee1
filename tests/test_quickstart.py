"""The README's main job, examples/quickstart.sh, run for real at a tiny size (its full size is in RESULTS.md)."""

import json
import os
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quickstart_runs_end_to_end_and_prints_the_before_after_table_beside_cem_alone(tmp_path):
    if not (ROOT / ".venv" / "bin" / "ariel-finetune").exists():
        import pytest

        pytest.skip("the quickstart runs the checkout's .venv, which bash .ci/test creates")
    env = dict(os.environ, QUICK_OUT=str(tmp_path / "qs"), QUICK_TRAJECTORIES="1", QUICK_TRAIN_STEPS="2",
               QUICK_TRIALS="3", QUICK_EVAL_EPISODES="2")  # fmt: skip
    res = subprocess.run(["bash", str(ROOT / "examples" / "quickstart.sh")], capture_output=True, text=True,
                         env=env, timeout=900)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    rate = r"\d\.\d\d ± \d\.\d\d"
    assert "| 2 episodes per direction, ± standard error | forward (target) | backward (reset) |" in res.stdout
    for row in ("before", "after"):
        assert re.search(rf"\| {row} \| {rate} \| {rate} \|", res.stdout), res.stdout[-2000:]
    assert (tmp_path / "qs" / "finetune" / "final" / "pretrained_model" / "config.json").exists()
    assert (tmp_path / "qs" / "finetune" / "success.png").exists()
    assert "Traceback" not in res.stderr
    # what the updates add: the same run without them, and the best prior skill held fixed, in the same table
    assert "| 2 episodes per direction, ± binomial standard error | forward (target) | backward (reset) |" in res.stdout
    for row in (r"before \(the offline policy, the prior mixtures\)", r"after 3 trials, CEM alone \(no updates\)",
                r"after 3 trials, CEM \+ \d+ updates", r"best prior skill held fixed \(put the [^)]*\)"):
        assert re.search(rf"\| {row} \| {rate} \| {rate} \|", res.stdout), (row, res.stdout[-2000:])
    assert re.search(r"what the updates added \(forward, after minus CEM alone\): [+-]\d\.\d\d", res.stdout)
    summary = json.loads((tmp_path / "qs" / "finetune" / "summary.json").read_text())
    comparison = summary["comparison"]
    assert set(comparison["best_prior_skill"]) == {"forward", "backward"}
    assert comparison["updates_add_forward"] == summary["eval_after"]["forward_success"] - comparison["cem_alone"][
        "forward_success"]
    cem = json.loads((tmp_path / "qs" / "finetune_cem_alone" / "summary.json").read_text())
    assert cem["updates"] == 0 and cem["trials"] == 3
