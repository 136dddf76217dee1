"""An ARIEL dataset edited by LeRobot's own ``lerobot-edit-dataset`` keeps its task directions.

LeRobot's edit tools write each new dataset with LeRobot's metadata only: ``meta/ariel_tasks.json`` is
not copied. The task strings are, and for registry tasks the task table is rebuilt from them, so
``ariel-dataset validate``/``info``/``merge``/``push`` and ``lerobot-train`` still tell forward from
backward. A task in neither the registry nor a table is one clear error. The Hub round trip (push, then
LeRobot's pull) is checked against stand-ins for huggingface_hub's upload and download that apply the
same allow/ignore patterns the real ones do.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from _cli import run_cli

from lerobot_ariel.task_table import TASK_TABLE_FILE, TaskTableError, read_task_table
from lerobot_ariel.tasks import default_registry

FORWARD_TASKS = ["duck_in_bowl", "cube_in_box"]


def _direction(task: str) -> str:
    return default_registry().get(task).direction


def _edit(env: dict, log: Path, *args) -> subprocess.Popen:
    exe = str(Path(sys.executable).with_name("lerobot-edit-dataset"))
    out = log.open("w")  # a file, not a pipe: LeRobot's import noise alone can fill a pipe
    return subprocess.Popen([exe, *map(str, args)], stdout=out, stderr=subprocess.STDOUT, env=env)


def _wait(proc: subprocess.Popen, log: Path) -> None:
    assert proc.wait(timeout=600) == 0, log.read_text()[-3000:]


@pytest.fixture(scope="module")
def edited(tmp_path_factory) -> dict[str, Path]:
    """A tiny 2-task collection and what lerobot-edit-dataset's delete, split, merge and remove_feature make
    of it; the source keeps its table, the results have none."""
    from lerobot_ariel.collect import CollectionConfig, collect

    base = tmp_path_factory.mktemp("edit")
    src = base / "src"
    collect(
        CollectionConfig(repo_id="local/src", root=src, tasks=list(FORWARD_TASKS), trajectories_per_task=2, steps=6,
                         with_images=False, next_observations=True),
        show_progress=False,
    )  # fmt: skip
    assert (src / TASK_TABLE_FILE).exists()
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(base / "home")}
    common = ["--repo_id=local/src", f"--root={src}"]
    # episodes alternate forward/backward per pair: 0-3 are the duck's, 4-7 the cube's
    jobs = {
        "deleted": ["--new_repo_id=local/deleted", f"--new_root={base / 'deleted'}",
                    "--operation.type=delete_episodes", "--operation.episode_indices=[0, 5]"],
        "split": [f"--new_root={base / 'split'}", "--operation.type=split",
                  '--operation.splits={"duck": [0, 1, 2, 3], "cube": [4, 5, 6, 7]}'],
        "removed": ["--new_repo_id=local/removed", f"--new_root={base / 'removed'}",
                    "--operation.type=remove_feature", "--operation.feature_names=['observation.next_state']"],
    }  # fmt: skip
    procs = {name: _edit(env, base / f"{name}.log", *common, *args) for name, args in jobs.items()}
    for name, proc in procs.items():
        _wait(proc, base / f"{name}.log")
    duck, cube = base / "split" / "duck", base / "split" / "cube"
    merged = base / "merged"
    log = base / "merged.log"
    _wait(
        _edit(env, log, "--new_repo_id=local/merged", f"--new_root={merged}", "--operation.type=merge",
              "--operation.repo_ids=['local/duck', 'local/cube']", f"--operation.roots=['{duck}', '{cube}']"),
        log,
    )  # fmt: skip
    out = {"src": src, "deleted": base / "deleted", "duck": duck, "cube": cube, "merged": merged,
           "removed": base / "removed"}  # fmt: skip
    for name, root in out.items():
        assert (root / "meta" / "info.json").exists(), name
        # what issue 14 is about: LeRobot writes its new datasets without the ARIEL task table
        assert (root / TASK_TABLE_FILE).exists() == (name == "src"), name
    return out


def _ariel_dataset(capsys, command: str, root: Path) -> tuple[int, str, str]:
    """``ariel-dataset COMMAND`` on the dataset at ``root``, in this process: (exit status, stdout, stderr)."""
    from lerobot_ariel.dataset_tools.cli import main

    rc = main([command, f"--dataset.root={root}"])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.parametrize("name", ["deleted", "duck", "cube", "merged", "removed"])
def test_validate_and_info_on_every_edited_dataset(edited, name, capsys):
    import pandas as pd

    root = edited[name]
    rc, out, err = _ariel_dataset(capsys, "validate", root)
    assert rc == 0 and out.startswith("ok:"), err
    tasks = list(pd.read_parquet(root / "meta" / "tasks.parquet").index)
    assert len(tasks) == {"duck": 2, "cube": 2}.get(name, 4)
    rc, out, err = _ariel_dataset(capsys, "info", root)
    assert rc == 0, err
    for task in tasks:
        assert f"| {task} | {_direction(task)} |" in out
    table = read_task_table(root)
    assert all(table[t]["direction"] == _direction(t) for t in tasks)
    assert all(table[table[t]["reverse"]]["reverse"] == t for t in tasks)  # each with its paired reverse task
    assert not (root / TASK_TABLE_FILE).exists()  # validate and info only read


def test_train_on_a_dataset_with_episodes_deleted_keeps_the_directions(edited, tmp_path):
    out = tmp_path / "train"
    data = edited["deleted"]
    res = run_cli(
        "lerobot-train", "--policy.type=ariel", "--policy.encoder=mlp", "--policy.next_observations=columns",
        "--policy.mlp_hidden_dims=[32,32]", "--steps=2", "--save_freq=2", "--batch_size=8", "--num_workers=0",
        "--policy.device=cpu", "--policy.push_to_hub=false", "--wandb.enable=false", "--dataset.repo_id=local/deleted",
        f"--dataset.root={data}", f"--output_dir={out}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    config = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert sorted(config["tasks"]) == sorted(read_task_table(edited["src"]).keys())
    assert config["task_directions"] == [_direction(t) for t in config["tasks"]]
    assert sorted(config["task_directions"]) == ["backward", "backward", "forward", "forward"]


def test_ariel_merge_of_edited_datasets_writes_the_table(edited, tmp_path):
    from lerobot_ariel.dataset_tools.merge import merge

    out = tmp_path / "merged"
    assert merge([edited["duck"], edited["cube"]], out, "local/ariel_merged") == 8
    table = json.loads((out / TASK_TABLE_FILE).read_text())
    assert {t: r["direction"] for t, r in table.items()} == {t: _direction(t) for t in read_task_table(edited["src"])}


def test_a_task_in_neither_table_nor_registry_is_one_clear_error(edited, tmp_path, capsys):
    from lerobot.datasets.dataset_tools import modify_tasks
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.policies.ariel.configuration_ariel import ARIELConfig
    from lerobot_ariel.policies.ariel.modeling_ariel import adopt_dataset

    root = tmp_path / "renamed"
    shutil.copytree(edited["deleted"], root)
    ds = LeRobotDataset("local/renamed", root=root)
    modify_tasks(ds, task_replacements={"put the duck in the bowl": "wipe the table"})  # lerobot-edit-dataset's
    rc, out, err = _ariel_dataset(capsys, "validate", root)
    line = err.strip().splitlines()[-1]
    assert rc == 2 and line.startswith("ariel-dataset: error: "), err
    assert "['wipe the table']" in line and "no meta/ariel_tasks.json" in line
    assert f"copy {TASK_TABLE_FILE}" in line and "label-rewards" in line
    with pytest.raises(TaskTableError, match="wipe the table"):
        read_task_table(root)
    # training does not stop for it (ARIEL trains on any rewarded data), it only has no directions
    cfg = ARIELConfig(device="cpu")
    adopt_dataset(cfg, LeRobotDataset("local/renamed", root=root).meta)
    assert "wipe the table" in cfg.tasks and cfg.task_directions == []
    # a table with the unknown task (here only it): its row, and the registry's for the rest
    (root / TASK_TABLE_FILE).write_text(json.dumps({"wipe the table": {"name": "wipe", "direction": "forward"}}))
    rc, out, err = _ariel_dataset(capsys, "info", root)
    assert rc == 0, err
    assert "| wipe the table | forward |" in out and "| take the duck out of the bowl | backward |" in out


class _Hub:
    """A dataset repo on a stand-in Hub: upload_folder and snapshot_download select files with
    huggingface_hub's own filter_repo_objects and the patterns LeRobot passes them."""

    def __init__(self, folder: Path):
        self.folder = folder

    def _copy(self, src: Path, dst: Path, allow, ignore) -> None:
        from huggingface_hub.utils import filter_repo_objects

        files = sorted(p.relative_to(src).as_posix() for p in src.rglob("*") if p.is_file())
        for rel in filter_repo_objects(files, allow_patterns=allow, ignore_patterns=ignore):
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src / rel, dst / rel)

    def api(self):
        hub = self

        class Api:
            def __init__(self, *a, **k):
                pass

            def upload_folder(self, *, folder_path, allow_patterns=None, ignore_patterns=None, **kw):
                hub._copy(Path(folder_path), hub.folder, allow_patterns, ignore_patterns)

            def __getattr__(self, name):  # create_repo, create_tag, ...
                return lambda *a, **k: None

        return Api

    def snapshot_download(self, repo_id, *, local_dir=None, cache_dir=None, allow_patterns=None,
                          ignore_patterns=None, **kw):  # fmt: skip
        dst = Path(local_dir) if local_dir is not None else Path(cache_dir) / repo_id.replace("/", "--")
        self._copy(self.folder, dst, allow_patterns, ignore_patterns)
        return str(dst)


def test_push_and_pull_keep_the_task_table(edited, tmp_path, monkeypatch, capsys):
    import lerobot.datasets.dataset_metadata as ldm
    import lerobot.datasets.lerobot_dataset as lds
    from huggingface_hub import DatasetCard
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot_ariel.dataset_tools.push import push

    hub = _Hub(tmp_path / "hub")
    monkeypatch.setattr(lds, "HfApi", hub.api())
    monkeypatch.setattr(DatasetCard, "push_to_hub", lambda self, **kw: None)
    for module in (ldm, lds):
        monkeypatch.setattr(module, "get_safe_version", lambda repo_id, revision, **kw: revision)
        monkeypatch.setattr(module, "snapshot_download", hub.snapshot_download)

    local = tmp_path / "local"
    shutil.copytree(edited["deleted"], local)
    push(local, "someone/ariel-edited")
    # ariel-dataset push sends the table along, rebuilt where LeRobot's tools dropped it
    pushed = json.loads((hub.folder / TASK_TABLE_FILE).read_text())
    assert pushed == read_task_table(edited["deleted"]) and pushed == json.loads((local / TASK_TABLE_FILE).read_text())
    # LeRobot's pulls bring it back: the metadata pull (allow_patterns="meta/") and the full one
    meta = LeRobotDatasetMetadata("someone/ariel-edited", root=tmp_path / "pulled_meta")
    assert json.loads((Path(meta.root) / TASK_TABLE_FILE).read_text()) == pushed
    ds = LeRobotDataset("someone/ariel-edited", root=tmp_path / "pulled")
    assert ds.num_episodes == 6 and json.loads((tmp_path / "pulled" / TASK_TABLE_FILE).read_text()) == pushed
    rc, out, err = _ariel_dataset(capsys, "validate", tmp_path / "pulled")
    assert rc == 0, err

    # a copy on the Hub without the table (pushed by lerobot-edit-dataset --push_to_hub): the registry covers it
    (hub.folder / TASK_TABLE_FILE).unlink()
    LeRobotDataset("someone/ariel-edited", root=tmp_path / "pulled_bare")
    assert not (tmp_path / "pulled_bare" / TASK_TABLE_FILE).exists()
    assert read_task_table(tmp_path / "pulled_bare") == pushed
