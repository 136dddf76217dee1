"""The online dataset's appends are transactions: whatever instant a run dies at, the next one finds the
committed dataset or the new one, never a mix, and no trajectory is lost or stored twice."""

import os

import numpy as np
import pytest

from lerobot_ariel.dataset_txn import DatasetTransaction
from lerobot_ariel.online.recorder import TrajectoryRecorder, online_features

KEYS = ["observation.state", "observation.environment_state"]


def _frames(feats, value, T=4):
    frames = {k: np.full((T, *feats[k]["shape"]), value, np.float32) for k in [*KEYS, "action"]}
    for k in KEYS:  # the observation after each action (the last one's too), as practice.rollout records it
        frames[k.replace("observation.", "observation.next_")] = frames[k] + 0.5
    frames["next.reward"] = np.r_[np.zeros(T - 1), 1.0].astype(np.float32)
    frames["next.done"] = np.r_[np.zeros(T - 1, bool), True]
    return frames


def _recorder(root):
    return TrajectoryRecorder(root, "local/online", online_features(KEYS, 48, z_dim=3), {"t": {}}, flush_every=10**6)


def _write(rec, trial):
    rec.write(trial, _frames(rec.feats, trial), "t", np.eye(3)[trial % 3], backward=bool(trial % 2), external=False)


def _committed(root, n):
    """A recorder at ``root`` whose dataset holds trials 0..n-1."""
    rec = _recorder(root)
    for t in range(n):
        _write(rec, t)
    rec.flush()
    return rec


def _trials_on_disk(root):
    rec = _recorder(root)  # recovers, as a resumed run does
    return [int(round(float(frames["action"][0, 0]))) for frames, *_ in rec.trajectories(KEYS)], rec


def _leftovers(root):
    names = {root.name, root.name + "_pending"}
    return sorted(p.name for p in root.parent.iterdir() if p.name.startswith(root.name) and p.name not in names)


@pytest.mark.parametrize("fail_at", range(6))
def test_an_append_killed_at_any_step_of_its_commit_leaves_old_or_new(tmp_path, monkeypatch, fail_at):
    """The commit's renames and removals, cut off one after another (an exception leaves the files as a kill
    would): the recovered dataset has every trajectory once, whole."""
    root = tmp_path / "online_data"
    rec = _committed(root, 3)
    assert rec.num_episodes == 3
    for t in range(3, 5):
        _write(rec, t)

    import lerobot_ariel.dataset_txn as txn_mod
    import lerobot_ariel.online.recorder as rec_mod

    calls = {"n": 0}
    real_replace, real_rmtree = os.replace, txn_mod.shutil.rmtree

    def counted(real):
        def f(*a, **k):
            if calls["armed"]:
                if calls["n"] == fail_at:
                    raise KeyboardInterrupt("killed")
                calls["n"] += 1
            return real(*a, **k)

        return f

    calls["armed"] = False
    monkeypatch.setattr(txn_mod.os, "replace", counted(real_replace))
    monkeypatch.setattr(txn_mod.shutil, "rmtree", counted(real_rmtree))
    monkeypatch.setattr(txn_mod.Path, "unlink", counted(txn_mod.Path.unlink))
    monkeypatch.setattr(rec_mod.Path, "unlink", txn_mod.Path.unlink)
    orig_swap = DatasetTransaction._swap

    def armed_swap(self):
        calls["armed"] = True
        try:
            orig_swap(self)
        finally:
            calls["armed"] = False

    monkeypatch.setattr(DatasetTransaction, "_swap", armed_swap)
    try:
        rec.flush()
        finished = True
    except KeyboardInterrupt:
        finished = False
    monkeypatch.undo()
    assert finished == (fail_at >= 5)  # rmtree stale .old, replace, replace, rmtree .old, unlink marker
    trials, rec = _trials_on_disk(root)
    assert trials == [0, 1, 2, 3, 4]  # committed ones and pending ones, each once
    assert rec.num_episodes == 5 and not _leftovers(root) and rec.pending() == []
    rec.flush()
    assert _trials_on_disk(root)[0] == [0, 1, 2, 3, 4]


def test_a_half_built_new_version_is_thrown_away(tmp_path):
    root = tmp_path / "online_data"
    rec = _committed(root, 2)
    _write(rec, 2)
    txn = DatasetTransaction(root)
    os.link(root / "meta" / "info.json", tmp_path / "keep")  # the committed metadata must not change in place
    before = (root / "meta" / "info.json").read_text()
    with pytest.raises(RuntimeError):
        with txn.new_version() as staging:
            (staging / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
            (staging / "data" / "chunk-000" / "file-009.parquet").write_bytes(b"PAR1 torn")  # no footer
            (staging / "meta" / "info.json").write_text("{}")
            raise RuntimeError("killed")
    assert (root / "meta" / "info.json").read_text() == before == (tmp_path / "keep").read_text()
    # a kill instead of an exception leaves the staging folder: the next run removes it
    txn.staging.mkdir()
    (txn.staging / "junk").write_text("x")
    trials, rec = _trials_on_disk(root)
    assert trials == [0, 1, 2] and not _leftovers(root)


def test_pending_files_a_commit_already_holds_are_dropped_not_appended_twice(tmp_path):
    root = tmp_path / "online_data"
    rec = _recorder(root)
    for t in range(3):
        _write(rec, t)
    kept = {p.name: p.read_bytes() for p in rec.pending()}
    rec.flush()
    for name, data in kept.items():  # killed after the commit, before its pending files were removed
        (rec.pending_dir / name).write_bytes(data)
    trials, rec = _trials_on_disk(root)
    assert trials == [0, 1, 2] and rec.pending() == []


def test_a_run_from_before_the_transactions_recovers_its_backup_and_drops_the_torn_file(tmp_path):
    import shutil

    root = tmp_path / "online_data"
    _committed(root, 2)
    shutil.copytree(root / "meta", root / "meta.bak")  # the old recorder's append, killed mid-write
    (root / "data" / "chunk-000" / "file-001.parquet").write_bytes(b"PAR1 torn")
    (root / "meta" / "info.json").write_text("{broken")
    trials, _ = _trials_on_disk(root)
    assert trials == [0, 1] and not (root / "data" / "chunk-000" / "file-001.parquet").exists()
