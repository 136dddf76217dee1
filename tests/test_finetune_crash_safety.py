"""ariel-finetune's crash safety: a real SIGKILL mid-run then --resume, a trajectory killed mid-write, and a
checkpoint that would run code."""

import json
import math
import os

import numpy as np
import pytest
import torch
from _cli import run_cli
from _finetune import ScheduledEnv, finetune_config, ft_args, sigkill_at_trial


def test_sigkill_mid_training_then_resume_keeps_every_trajectory(offline, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_ariel.online.recorder import TrajectoryRecorder

    prior, policy_dir = offline
    out = tmp_path / "ft"
    args = ft_args(policy_dir, prior, out, "--total_trials=24", "--eval_every=8", "--eval_episodes=0",
                    "--external_reset_every=5", "--dataset_flush_every=3")  # fmt: skip
    sigkill_at_trial(args, out, 11)  # past the checkpoint at 8, with trajectories pending
    state_file = out / "loop_state.json"

    rec = TrajectoryRecorder(out / "online_data", "local/x", {}, {})  # read what is on disk, as the resumed run will
    before = [z for _, z, *_ in rec.trajectories(["observation.state", "observation.environment_state"])]
    assert len(before) >= 11

    res = run_cli("ariel-finetune", *args, "--resume=true")
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"resumed at trial {len(before)}" in res.stdout
    state = json.loads(state_file.read_text())
    assert state["trial"] == 24 and [h["trial"] for h in state["history"]] == list(range(24))
    assert state["scheduled_resets"] == math.ceil(24 / 5)
    if len(before) % 5:  # the scene was set up again after the crash (not when a scheduled reset came next)
        assert state["unscheduled_resets"] >= 1
    ds = LeRobotDataset("local/x", root=out / "online_data")
    assert ds.meta.total_episodes == 24
    z = np.asarray(ds.hf_dataset.data.column("observation.task_embedding").combine_chunks().flatten())
    z = z.reshape(24, 10, -1)[:, 0]
    assert np.allclose(z[: len(before)], np.stack(before))  # nothing completed before the kill was lost
    assert not list((out / "online_data_pending").glob("*.npz"))


def test_a_trajectory_killed_mid_write_is_neither_read_nor_kept(tmp_path):
    from lerobot_ariel.online.recorder import TrajectoryRecorder, online_features

    keys = ["observation.state", "observation.environment_state"]
    feats = online_features(keys, 48, z_dim=4)
    T = 5
    frames = {k: np.zeros((T, *feats[k]["shape"]), np.float32) for k in feats if k.startswith("observation.next_")}
    frames |= {k: np.zeros((T, *feats[k]["shape"]), np.float32) for k in [*keys, "action"]}
    frames |= {"next.reward": np.r_[np.zeros(T - 1), 1.0].astype(np.float32), "next.done": np.zeros(T, bool)}
    rec = TrajectoryRecorder(tmp_path / "data", "local/x", feats, {}, flush_every=100)
    rec.write(0, frames, "t", np.ones(4), backward=False, external=True)
    assert [p.name for p in rec.pending_dir.iterdir()] == ["00000000.npz"]  # no temporary left behind
    partial = rec.pending_dir / "00000001.npz.partial"
    partial.write_bytes(b"PK\x03\x04 half a zip")  # what a SIGKILL inside np.savez leaves
    assert rec.pending() == [rec.pending_dir / "00000000.npz"]
    rec = TrajectoryRecorder(tmp_path / "data", "local/x", feats, {}, flush_every=100)  # the resumed run
    assert not partial.exists()
    (got,) = list(rec.trajectories(keys))
    assert np.allclose(got[1], 1.0) and got[4] is True
    assert rec.flush() == 1 and rec.num_episodes == 1


def test_a_checkpoint_that_would_run_code_is_refused_in_one_line(offline, tmp_path):
    from lerobot_ariel.online.finetune import FinetuneError, Finetuner

    _, policy_dir = offline
    kw = dict(total_trials=2, trajectory_length=3, warmup_trajectories=5, batch_size=8, eval_episodes=0,
              eval_every=1, dataset_flush_every=1)  # fmt: skip
    Finetuner(finetune_config(policy_dir, tmp_path / "run", **kw), env=ScheduledEnv(lambda t, d: False)).run(progress=False)
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    ckpt = tmp_path / "run" / "checkpoints" / (tmp_path / "run" / "checkpoints" / "last.txt").read_text().strip()
    torch.save({"optimizer": Payload()}, ckpt / "training_state.pt")
    with pytest.raises(FinetuneError, match="not a checkpoint this can load") as err:
        Finetuner(finetune_config(policy_dir, tmp_path / "run", resume=True, **kw), env=ScheduledEnv(lambda t, d: False))
    assert "\n" not in str(err.value) and not marker.exists()
    torch.load(ckpt / "training_state.pt", weights_only=False)  # the payload is live: a full unpickle runs it
    assert marker.exists()
