"""`lerobot-eval --env.type=ariel_widowx` runs for real, with a small stock LeRobot policy (ACT,
randomly initialised) standing in until the `ariel` policy exists: the plug-in is found, the env is
built and stepped through LeRobot's rollout, success is reported and videos are written."""

import json
import subprocess
import sys
from pathlib import Path

import torch


def _save_act_policy(out: Path) -> None:
    from lerobot.envs.utils import env_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_ariel.envs import ArielWidowXEnvConfig

    feats = env_to_policy_features(ArielWidowXEnvConfig(task="duck_in_bowl", obs_type="state"))
    cfg = ACTConfig(
        input_features={k: v for k, v in feats.items() if k != "action"},
        output_features={"action": feats["action"]},
        dim_model=32,
        n_heads=2,
        dim_feedforward=64,
        n_encoder_layers=1,
        n_decoder_layers=1,
        chunk_size=5,
        n_action_steps=5,
        use_vae=False,
        pretrained_backbone_weights=None,
        device="cpu",
        push_to_hub=False,
    )
    stats = {k: {"mean": torch.zeros(v.shape), "std": torch.ones(v.shape)} for k, v in feats.items()}
    ACTPolicy(cfg).save_pretrained(out)
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    pre.save_pretrained(out)
    post.save_pretrained(out)


def test_lerobot_eval_on_the_sim(tmp_path):
    policy_dir = tmp_path / "policy"
    _save_act_policy(policy_dir)
    out_dir = tmp_path / "eval"
    cmd = [
        str(Path(sys.executable).with_name("lerobot-eval")),
        f"--policy.path={policy_dir}",
        "--policy.device=cpu",
        "--env.type=ariel_widowx",
        "--env.task=put the duck in the bowl",
        "--env.obs_type=state",
        "--env.episode_length=12",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        f"--output_dir={out_dir}",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((out_dir / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
    assert 0.0 <= info["overall"]["pc_success"] <= 100.0
    videos = list((out_dir / "videos").rglob("*.mp4"))
    assert len(videos) == 2 and all(v.stat().st_size > 1000 for v in videos)
