"""A fine-tuning run on disk: the loop state, checkpoints and the deployed policy.

``loop_state.json`` (counters, both mixtures and their windows, the RNG, the history) is rewritten
atomically after every trial; ``checkpoints/<trial>/`` (policy, processors, optimiser, torch RNG) every
``eval_every`` trials, named in ``checkpoints/last.txt`` once complete. The online trajectories
themselves are in ``online_data/`` (see ``recorder.py``).
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from ..dataset_schema import BACKWARD, FORWARD
from ..dataset_txn import atomic_write_text
from .config import FinetuneConfig, FinetuneError

LOOP_STATE = "loop_state.json"
CHECKPOINTS = "checkpoints"
ONLINE_DATA = "online_data"
PENDING = ONLINE_DATA + "_pending"


@dataclass
class LoopState:
    """Everything about the run except the networks, written after every trajectory."""

    trial: int = 0
    direction: str = FORWARD
    env_steps: int = 0
    updates: int = 0
    scheduled_resets: int = 0  # every N trials
    unscheduled_resets: int = 0  # the scene needed a person (an object out of reach)
    reward_sum: float = 0.0
    successes: dict[str, int] = field(default_factory=lambda: {FORWARD: 0, BACKWARD: 0})
    attempts: dict[str, int] = field(default_factory=lambda: {FORWARD: 0, BACKWARD: 0})
    history: list[dict] = field(default_factory=list)  # one row per trial
    evals: list[dict] = field(default_factory=list)
    cem: dict[str, dict] = field(default_factory=dict)
    rng: dict = field(default_factory=dict)
    checkpoint_trial: int = 0
    wall_s: float = 0.0

    @property
    def interventions(self) -> int:
        return self.scheduled_resets + self.unscheduled_resets


class RunDir:
    """The output directory of one run."""

    def __init__(self, out: Path):
        self.out = Path(out)

    def holds_run(self) -> bool:
        return (self.out / LOOP_STATE).exists()

    def holds_online_data(self) -> bool:
        return (self.out / ONLINE_DATA / "meta").exists() or any((self.out / PENDING).glob("*.npz"))

    def resuming(self, resume: bool) -> bool:
        """Whether this run goes on from the folder's run (``--resume=true``); refuses the cases that lose data."""
        if not resume and self.holds_run():
            raise FinetuneError(f"{self.out} holds a fine-tuning run: add --resume=true, or choose another output_dir")
        if resume and not self.holds_run():
            if self.holds_online_data():
                raise FinetuneError(f"{self.out} has online data but no loop state: it is not a run this can resume")
            # killed in start-up, before the loop state was first written: nothing to resume, start afresh
            print(f"[ariel-finetune] nothing to resume in {self.out} yet: starting the run", flush=True)
        return resume and self.holds_run()

    def start(self, cfg: FinetuneConfig) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "finetune_config.json").write_text(json.dumps(jsonable(cfg), indent=2))

    def read_loop_state(self) -> dict:
        return json.loads((self.out / LOOP_STATE).read_text())

    def write_loop_state(self, state: LoopState) -> None:
        # fsynced: after a power cut the loop state is the old one or the new one
        atomic_write_text(self.out / LOOP_STATE, json.dumps(asdict(state)))

    def last_checkpoint(self) -> Path | None:
        marker = self.out / CHECKPOINTS / "last.txt"
        if not marker.exists():
            return None
        return self.out / CHECKPOINTS / marker.read_text().strip()

    def write_checkpoint(self, trial: int, save_policy, training_state: dict) -> Path:
        """``save_policy(path)`` writes the pretrained_model; the directory appears whole, then last.txt names it."""
        ckpt = self.out / CHECKPOINTS / f"{trial:06d}"
        tmp = ckpt.with_name(ckpt.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        save_policy(tmp / "pretrained_model")
        torch.save(training_state, tmp / "training_state.pt")
        shutil.rmtree(ckpt, ignore_errors=True)
        os.replace(tmp, ckpt)
        atomic_write_text(self.out / CHECKPOINTS / "last.txt", ckpt.name)
        return ckpt

    def read_training_state(self, ckpt: Path, device: str) -> dict:
        try:  # tensors and plain containers only: a checkpoint from elsewhere cannot run code here
            return torch.load(ckpt / "training_state.pt", weights_only=True, map_location=device)
        except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError) as e:  # torn, foreign or hostile
            first = (str(e).strip().splitlines() or [""])[0][:160]
            raise FinetuneError(
                f"{ckpt / 'training_state.pt'} is not a checkpoint this can load ({type(e).__name__}: {first}): remove "
                f"{ckpt} and write an earlier checkpoint's name into {self.out / CHECKPOINTS / 'last.txt'}"
            ) from None

    def write_final(self, save_policy, summary: dict) -> Path:
        path = self.out / "final" / "pretrained_model"
        shutil.rmtree(path, ignore_errors=True)
        save_policy(path)
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2))
        return path


def jsonable(cfg: FinetuneConfig) -> dict:
    import draccus

    try:
        return json.loads(json.dumps(draccus.encode(cfg), default=str))
    except Exception:  # noqa: BLE001 - the saved copy is for people; never fail a run over it
        return {"repr": repr(cfg)}
