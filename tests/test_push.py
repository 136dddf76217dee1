"""push: the dataset card lists tasks and directions; the upload goes through LeRobot's push_to_hub.

The Hub is not reachable from tests: the upload is checked against a stand-in for huggingface_hub's
HfApi (what LeRobot would send), and the real CLI is run offline for its error.
"""

import subprocess
import sys
from pathlib import Path

import pytest
from _cli import collect_tiny


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    root = tmp_path_factory.mktemp("push") / "prior"
    collect_tiny(root, "cube_in_box", trajectories=1, steps=5)
    return root


class _FakeApi:
    calls: list = []

    def __init__(self, *a, **k):
        pass

    def __getattr__(self, name):
        def record(*args, **kwargs):
            _FakeApi.calls.append((name, kwargs))

        return record


def test_push_uploads_the_dataset_with_a_task_card(collected, monkeypatch):
    import lerobot.datasets.lerobot_dataset as lds
    from huggingface_hub import DatasetCard
    from lerobot_ariel.dataset_tools.push import push

    pushed_cards = []
    monkeypatch.setattr(lds, "HfApi", _FakeApi)
    monkeypatch.setattr(DatasetCard, "push_to_hub", lambda self, **kw: pushed_cards.append((str(self), kw)))
    _FakeApi.calls.clear()
    push(collected, "someone/ariel-prior")
    names = [c[0] for c in _FakeApi.calls]
    assert "create_repo" in names and "upload_folder" in names
    upload = dict(_FakeApi.calls)["upload_folder"]
    assert Path(upload["folder_path"]) == collected and upload["repo_type"] == "dataset"
    ((card, kw),) = pushed_cards
    assert kw["repo_id"] == "someone/ariel-prior"
    assert "| put the cube in the box | forward | 1 | 5 |" in card
    assert "| take the cube out of the box | backward | 1 | 5 |" in card
    assert "ariel" in card and "walke2022ariel" in card


def test_push_cli_errors(collected):
    from _cli import run_cli

    res = run_cli("ariel-dataset", "push", f"--dataset.root={collected}", "--dataset.repo_id=local/x")
    assert res.returncode == 2 and "must be a Hub id" in res.stderr
    exe = str(Path(sys.executable).with_name("ariel-dataset"))
    offline = {**__import__("os").environ, "HF_HUB_OFFLINE": "1"}
    res = subprocess.run([exe, "push", f"--dataset.root={collected}", "--dataset.repo_id=someone/x"],
                         capture_output=True, text=True, env=offline)  # fmt: skip
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith("ariel-dataset: error: push to someone/x failed")
