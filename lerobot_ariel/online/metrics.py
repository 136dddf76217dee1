"""What a fine-tuning run reports: metrics.jsonl (and TensorBoard, wandb), the eval lines, summary.json, plots."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from ..dataset_schema import BACKWARD, DIRECTIONS, FORWARD
from .config import FinetuneConfig, FinetuneError
from .run_state import LoopState, jsonable

log = logging.getLogger(__name__)


class MetricsLogger:
    """metrics.jsonl always; TensorBoard and wandb when asked for (and installed)."""

    def __init__(self, out: Path, cfg: FinetuneConfig):
        self.file = open(out / "metrics.jsonl", "a")  # noqa: SIM115 - closed in close()
        self.tb = self.wandb = None
        if cfg.tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError as e:
                raise FinetuneError("--tensorboard=true needs the tensorboard package: pip install tensorboard") from e
            self.tb = SummaryWriter(str(out / "tensorboard"))
        if cfg.wandb:
            try:
                import wandb
            except ImportError as e:
                raise FinetuneError("--wandb=true needs the wandb package: pip install wandb") from e
            self.wandb = wandb.init(project="lerobot-ariel", dir=str(out), config=jsonable(cfg), resume="allow")

    def log(self, kind: str, row: dict, step: int) -> None:
        self.file.write(json.dumps({"kind": kind, **row}) + "\n")
        self.file.flush()
        numeric = {f"{kind}/{k}": float(v) for k, v in row.items() if isinstance(v, (int, float, bool))}
        if self.tb is not None:
            for k, v in numeric.items():
                self.tb.add_scalar(k, v, step)
        if self.wandb is not None:
            self.wandb.log(numeric, step=step)

    def log_eval(self, state: LoopState, result: dict) -> dict:
        """An evaluation with the run's counters and EARL's continuing average reward; one printed line."""
        result = {**result, "interventions": state.interventions, "env_steps": state.env_steps,
                  "continuing_average_reward": state.reward_sum / max(1, state.env_steps)}  # fmt: skip
        state.evals.append(result)
        self.log("eval", result, state.trial)
        parts = [f"{k}={v:.2f}" for k, v in result.items() if isinstance(v, float)]
        log.info("eval at trial %d: %s", state.trial, " ".join(parts))
        print(f"[ariel-finetune] trial {state.trial}: " + " ".join(parts), flush=True)
        return result

    def close(self) -> None:
        self.file.close()
        if self.tb is not None:
            self.tb.close()
        if self.wandb is not None:
            self.wandb.finish()


def summary(state: LoopState, descriptions: dict[str, str], deployed_tasks: dict[str, str]) -> dict:
    """summary.json: the before/after table, interventions and EARL's deployed-policy evaluation."""
    first, last = (state.evals[0], state.evals[-1]) if state.evals else ({}, {})
    return {
        "target_task": descriptions[FORWARD],
        "reset_task": descriptions[BACKWARD],
        "trials": state.trial,
        "env_steps": state.env_steps,
        "updates": state.updates,
        "interventions": state.interventions,
        "scheduled_resets": state.scheduled_resets,
        "unscheduled_resets": state.unscheduled_resets,
        "training_success": {d: state.successes[d] / max(1, state.attempts[d]) for d in DIRECTIONS},
        "eval_before": {k: v for k, v in first.items() if k.endswith("_success")},
        "eval_after": {k: v for k, v in last.items() if k.endswith("_success")},
        "deployed_policy_evaluation": float(np.mean([e.get("forward_success", 0.0) for e in state.evals]))
        if state.evals
        else None,
        "continuing_average_reward": state.reward_sum / max(1, state.env_steps),
        "z_forward_task": deployed_tasks[FORWARD],
        "z_backward_task": deployed_tasks[BACKWARD],
        "wall_s": state.wall_s,
    }
