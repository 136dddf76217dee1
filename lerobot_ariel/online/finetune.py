"""ARIEL's online phase (Algorithm 1): reset-free fine-tuning with CEM over task embeddings.

Each trial is one M-step trajectory in the current direction d, with one z sampled from q_d for the
whole trajectory. z is the policy's task input and is stored with every transition. Between trials
only the arm is reset; every N trials a person resets the scene (an intervention). The direction
switches only when a trial succeeds. q_d is refitted on the recent successful z's (see ``cem.py``), and
the actor-critic gets AWAC updates on a mix of prior and online transitions.

Crash safety: each trajectory is in the online LeRobotDataset as soon as it ends; after it, the loop
state (counters, both mixtures, RNG) is written atomically; policy and optimiser are checkpointed every
``eval_every`` trials. ``--resume=true`` reloads the last checkpoint, rebuilds the replay buffer from the
dataset and replays the bookkeeping of trajectories recorded after that checkpoint.
"""

from __future__ import annotations

import contextlib
import copy
import json
import logging
import os
import pickle
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..dataset_schema import DONE, REWARD
from ..dataset_txn import atomic_write_text
from ..errors import ArielError
from ..policies.ariel.configuration_ariel import MC_RETURN, TASK_EMBEDDING
from .buffer import OnlineBuffer, mc_returns, prior_sample, to_policy_batch
from .cem import TaskEmbeddingCEM
from .config import FinetuneConfig
from .recorder import TrajectoryRecorder, online_features
from .trial_env import BACKWARD, FORWARD, SimTrialEnv, TrialEnv

log = logging.getLogger(__name__)

LOOP_STATE = "loop_state.json"
CHECKPOINTS = "checkpoints"
ONLINE_DATA = "online_data"


class FinetuneError(ArielError):
    """A configuration or input that fine-tuning cannot use; the message says what to change."""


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


def _atomic_write(path: Path, text: str) -> None:
    atomic_write_text(path, text)  # fsynced: after a power cut the loop state is the old one or the new one


class Finetuner:
    def __init__(self, cfg: FinetuneConfig, env: TrialEnv | None = None, eval_env: TrialEnv | None = None):
        from lerobot.policies.factory import make_pre_post_processors

        from ..policies.ariel.modeling_ariel import ARIELPolicy

        if cfg.policy is None or cfg.policy.pretrained_path is None:
            raise FinetuneError("give the offline policy: --policy.path=<checkpoint>/pretrained_model")
        if cfg.policy.type != "ariel":
            raise FinetuneError(f"--policy.path is a {cfg.policy.type!r} policy; ariel-finetune needs an ariel one")
        if cfg.output_dir is None:
            raise FinetuneError("give --output_dir (where the online data, checkpoints and plots go)")
        self.cfg = cfg
        self.out = Path(cfg.output_dir)
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)

        # ---- where to resume from (the networks of the last checkpoint, if any)
        self.state = LoopState()
        if not cfg.resume and (self.out / LOOP_STATE).exists():
            raise FinetuneError(f"{self.out} holds a fine-tuning run: add --resume=true, or choose another output_dir")
        self.resuming = cfg.resume and (self.out / LOOP_STATE).exists()
        if cfg.resume and not self.resuming:
            pending = self.out / (ONLINE_DATA + "_pending")
            if (self.out / ONLINE_DATA / "meta").exists() or any(pending.glob("*.npz")):
                raise FinetuneError(f"{self.out} has online data but no {LOOP_STATE}: it is not a run this can resume")
            # killed in start-up, before the loop state was first written: nothing to resume, start afresh
            print(f"[ariel-finetune] nothing to resume in {self.out} yet: starting the run", flush=True)
        ckpt = self._last_checkpoint() if self.resuming else None
        policy_dir = ckpt / "pretrained_model" if ckpt else Path(cfg.policy.pretrained_path)

        # config=cfg.policy: the --policy.* overrides (lr, beta, ...) apply to the loaded networks
        self.policy = ARIELPolicy.from_pretrained(policy_dir, config=cfg.policy)
        self.policy.to(cfg.device)
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=str(policy_dir))
        pcfg = self.policy.config
        self.tasks = list(pcfg.tasks)
        self.z_dim = len(self.tasks)
        self.obs_keys = [*self.policy.state_keys, *([self.policy.camera_key] if self.policy.camera_key else [])]
        self.image_size = pcfg.image_size or cfg.env.image_size
        obs_type = "pixels_state" if self.policy.camera_key else "state"
        if self.policy.camera_key and "observation.environment_state" not in self.policy.state_keys:
            obs_type = "pixels_agent_pos"

        # ---- worlds: the training env is never used for evaluation, so its scene is never disturbed
        self.env = env or SimTrialEnv(cfg.env.task, obs_type=obs_type, image_size=self.image_size, seed=cfg.seed)
        self.eval_env = eval_env
        if self.eval_env is None and cfg.eval_episodes and env is None:
            self.eval_env = SimTrialEnv(cfg.env.task, obs_type=obs_type, image_size=self.image_size, seed=cfg.seed + 1)
        self.descriptions = {d: self.env.task_description(d) for d in (FORWARD, BACKWARD)}
        self.target_known = all(self.descriptions[d] in self.tasks for d in (FORWARD, BACKWARD))

        # ---- data: prior transitions, online buffer, online dataset
        self.prior = self._load_prior()
        frac = cfg.prior_fraction if (self.target_known or not cfg.prior_only_for_known_target) else 0.0
        self.prior_batch = int(round(frac * cfg.batch_size)) if self.prior is not None else 0
        shapes = {k: self._frame_shape(k) for k in self.obs_keys}
        shapes["action"] = (self.policy.action_dim,)
        self.buffer = OnlineBuffer(shapes, self.z_dim, discount=pcfg.discount)
        table = self._task_table()
        self.recorder = TrajectoryRecorder(
            self.out / ONLINE_DATA,
            f"local/ariel_online_{self.env.forward_task}",
            online_features(self.obs_keys, self.image_size, self.z_dim),
            table,
            flush_every=cfg.dataset_flush_every,
        )

        # ---- CEM over z, one mixture per direction
        self.cem = {
            d: TaskEmbeddingCEM(d, self.z_dim, cfg.cem, seed=cfg.seed + i) for i, d in enumerate((FORWARD, BACKWARD))
        }
        saved = json.loads((self.out / LOOP_STATE).read_text()) if self.resuming else {}
        if set(saved.get("cem", {})) != set(self.cem):  # resumed: the saved mixtures replace these anyway
            self._init_cem()

        self.optimizer = pcfg.get_optimizer_preset().build(self.policy.get_optim_params())
        self.anchor_actor = None
        if cfg.actor_anchor:  # always the offline actor
            if ckpt is None:  # the networks just loaded are the offline ones
                anchor = copy.deepcopy(self.policy.actor)
            else:  # resumed: not the checkpoint's actor but the one the run started from
                with torch.random.fork_rng():  # building it draws initial weights: keep the run's random stream
                    anchor = ARIELPolicy.from_pretrained(Path(cfg.policy.pretrained_path), config=cfg.policy).actor
            self.anchor_actor = anchor.to(cfg.device).eval().requires_grad_(False)
        # The Polyak-averaged actor that acts and is deployed. A checkpoint's pretrained_model holds it (what
        # lerobot-eval should run); the trained actor rides in training_state.pt (see _resume).
        self.ema_actor = copy.deepcopy(self.policy.actor).eval().requires_grad_(False) if cfg.actor_ema else None
        if self.resuming:
            self._resume(ckpt, saved)
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "finetune_config.json").write_text(json.dumps(_jsonable(cfg), indent=2))
            self._save_loop_state()  # from here on the run can be resumed
        self.logger = _MetricsLogger(self.out, cfg)

    # ---- setup helpers -------------------------------------------------------------------------
    def _frame_shape(self, key: str) -> tuple[int, ...]:
        shape = tuple(self.policy.config.input_features[key].shape)
        if key == self.policy.camera_key:
            c, h, w = shape
            return (h, w, c)
        return shape

    def _load_prior(self):
        from ..replay import load_transition_store

        spec = self.cfg.prior
        if not spec.given or self.cfg.prior_fraction == 0:
            return None
        root = spec.root
        if root is None:
            from lerobot.utils.constants import HF_LEROBOT_HOME

            root = HF_LEROBOT_HOME / spec.repo_id
        if not (Path(root) / "meta" / "info.json").exists():
            raise FinetuneError(f"--prior.root={root} is not a LeRobotDataset (no meta/info.json)")
        store = load_transition_store(root, spec.repo_id or "local/prior")
        unknown = [t for t in store.tasks if t not in self.tasks]
        if unknown:
            raise FinetuneError(f"the prior data has tasks the policy does not know: {'; '.join(unknown)}")
        missing_keys = [k for k in self.obs_keys if k not in store.numeric and k not in store.images]
        if missing_keys:
            raise FinetuneError(f"the prior data lacks {missing_keys}, which this policy takes as input")
        self.prior_columns = [self.tasks.index(t) for t in store.tasks]
        return store

    def _task_table(self) -> dict:
        registry = getattr(getattr(self.env, "env", None), "registry", None)
        if registry is None:
            return {}
        table = registry.to_dict()
        return {k: v for k, v in table.items() if k in self.descriptions.values()}

    def _init_cem(self) -> None:
        """Algorithm 1, line 2: q_f, q_b fitted on the prior data's task vectors (or the policy's tasks)."""
        eye = np.eye(self.z_dim)
        if self.prior is not None:
            idx = np.asarray(self.prior_columns)[self.prior.task_index.astype(int)]
        else:
            idx = np.arange(self.z_dim)  # no prior data given: every prior task once
        directions = list(self.policy.config.task_directions) or [None] * self.z_dim
        for d, q in self.cem.items():
            sel = idx
            if self.cfg.cem_init == "direction":
                if directions[0] is None:
                    raise FinetuneError("cem_init=direction needs the policy's task_directions (an ariel dataset)")
                sel = idx[np.asarray([directions[i] == d for i in idx])]
            q.fit_prior(eye[sel])
        if self.cfg.demos.given:
            from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

            meta = LeRobotDatasetMetadata(self.cfg.demos.repo_id or "local/demos", root=self.cfg.demos.root)
            demo_tasks = list(meta.tasks.index)
            known = [t for t in demo_tasks if t in self.tasks]
            if not known:
                raise FinetuneError(
                    f"the demos' tasks {demo_tasks} are not among the policy's tasks: train the offline policy on "
                    "the prior data plus the demos first, so the demos have a task vector"
                )
            self.cem[FORWARD].fit_point(eye[self.tasks.index(known[0])])

    # ---- acting --------------------------------------------------------------------------------
    def act(self, obs: dict, z: np.ndarray, explore: bool) -> np.ndarray:
        from lerobot.envs.utils import preprocess_observation

        batch = preprocess_observation(_batched(obs))
        batch[TASK_EMBEDDING] = torch.from_numpy(np.asarray(z, np.float32))[None]
        batch = self.pre(batch)
        action = self.policy.select_action(batch, sample=explore, std_scale=self.cfg.explore_std_scale)
        return self.post(action)[0].cpu().numpy().astype(np.float32)

    @contextlib.contextmanager
    def acting_actor(self):
        """The actor that acts and is deployed in place: the Polyak average with --actor_ema, else the trained one."""
        if self.ema_actor is None:
            yield self.policy.actor
            return
        trained, self.policy.actor = self.policy.actor, self.ema_actor
        try:
            yield self.policy.actor
        finally:
            self.policy.actor = trained

    def _update_ema(self) -> None:
        with torch.no_grad():
            for avg, p in zip(self.ema_actor.parameters(), self.policy.actor.parameters(), strict=True):
                avg.lerp_(p, self.cfg.actor_ema)

    @contextlib.contextmanager
    def perturbed_actor(self, scale: float):
        """The actor with N(0, (scale * std of each weight tensor)^2) added, restored on exit."""
        actor = self.policy.actor
        saved = [p.detach().clone() for p in actor.parameters()]
        with torch.no_grad():
            for p in actor.parameters():
                std = float(p.std()) if p.numel() > 1 else 1.0
                noise = self.rng.normal(0.0, scale * std, size=tuple(p.shape)).astype(np.float32)
                p.add_(torch.from_numpy(noise).to(p.device))
        try:
            yield actor
        finally:
            with torch.no_grad():
                for p, p0 in zip(actor.parameters(), saved, strict=True):
                    p.copy_(p0)

    def rollout(self, env: TrialEnv, obs: dict, z: np.ndarray, explore: bool) -> tuple[dict, list[float]]:
        frames: dict[str, list] = {k: [] for k in [*self.obs_keys, "action"]}
        rewards: list[float] = []
        for _ in range(self.cfg.trajectory_length):
            action = self.act(obs, z, explore)
            for k in self.obs_keys:
                frames[k].append(_env_value(obs, k))
            frames["action"].append(action)
            obs, r = env.step(action)
            rewards.append(r)
        out = {k: np.stack(v) for k, v in frames.items()}
        out[REWARD] = np.asarray(rewards, np.float32)
        done = np.zeros(len(rewards), bool)
        done[-1] = True
        out[DONE] = done
        return out, rewards

    # ---- Algorithm 1 ---------------------------------------------------------------------------
    def run_trial(self) -> dict:
        cfg, st = self.cfg, self.state
        reason = None
        if st.trial % cfg.external_reset_every == 0:
            reason = "scheduled"
        elif self.env.needs_external_reset():
            reason = "unscheduled"
        self.env.set_direction(st.direction)
        obs = self.env.external_reset() if reason else self.env.arm_reset()
        d = st.direction
        z = self.cem[d].sample(self.rng)
        with self.acting_actor():
            if cfg.explore_param_noise:
                with self.perturbed_actor(cfg.explore_param_noise):
                    frames, rewards = self.rollout(self.env, obs, z, explore=False)
            else:
                frames, rewards = self.rollout(self.env, obs, z, explore=cfg.explore)
        success = self.env.end_trial(rewards)
        backward = d == BACKWARD
        self.recorder.write(self.state.trial, frames, self.descriptions[d], z, backward, reason is not None)
        self.buffer.add_trajectory(frames, z, backward)
        row = self._bookkeep(d, z, success, reason, rewards)
        if st.trial > cfg.warmup_trajectories and cfg.updates_per_trajectory:
            row.update(self.train(cfg.updates_per_trajectory))
        return row

    def _bookkeep(self, d: str, z: np.ndarray, success: bool, reason: str | None, rewards: list[float]) -> dict:
        """Counters, CEM and direction after one trial: the same code replays trials on --resume."""
        st = self.state
        if reason == "scheduled":
            st.scheduled_resets += 1
        elif reason == "unscheduled":
            st.unscheduled_resets += 1
        refit = self.cem[d].record(z, success)
        st.attempts[d] += 1
        st.successes[d] += int(success)
        st.env_steps += len(rewards)
        st.reward_sum += float(np.sum(rewards))
        row = {"trial": st.trial, "direction": d, "success": bool(success), "refit": refit,
               "external_reset": reason or "", "interventions": st.interventions,
               "z_task": self.tasks[int(np.argmax(z))]}  # fmt: skip
        st.history.append(row)
        if success:  # the direction switches only on success
            st.direction = BACKWARD if d == FORWARD else FORWARD
        st.trial += 1
        return dict(row)

    def train(self, steps: int) -> dict:
        cfg = self.cfg
        online_batch = cfg.batch_size - self.prior_batch
        if online_batch and self.buffer.num_transitions == 0:  # prior-only updates need no online data
            return {}
        self.policy.train()
        info = {}
        grad_clip = self.policy.config.grad_clip_norm
        for _ in range(steps):
            parts = [self.buffer.sample(online_batch, self.rng)] if online_batch else []
            if self.prior_batch:
                parts.append(prior_sample(self.prior, self.prior_batch, self.rng, self.z_dim, self.prior_columns))
            columns = self.policy.config.next_observations == "columns"
            batch = self.pre(to_policy_batch(parts, self.obs_keys, next_columns=columns))
            if self.policy.config.mc_return_bound or self.policy.config.mc_advantage:
                # added after the processors: they drop unknown keys
                batch[MC_RETURN] = mc_returns(parts).to(self.cfg.device)
            loss, info = self.policy.forward(batch, anchor=self.anchor_actor, anchor_weight=cfg.actor_anchor)
            self.optimizer.zero_grad()
            loss.backward()
            if grad_clip:
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), grad_clip)
            self.optimizer.step()
            self.policy.update()
            if self.ema_actor is not None:
                self._update_ema()
            self.state.updates += 1
        return {k: info[k] for k in ("critic_loss", "policy_loss", "q1", "advantage") if k in info}

    def deployed_z(self, d: str) -> np.ndarray:
        q = self.cem[d]
        return q.means[int(np.argmax(q.weights))].astype(np.float32)

    def evaluate(self, directions: tuple[str, ...] = (FORWARD, BACKWARD)) -> dict:
        """Episodic evaluation (reset before every trial) of the forward and the backward controller.

        Each episode's z is drawn from the direction's current mixture, as the controller is deployed, with
        a generator of its own: the training random streams are left untouched."""
        env = self.eval_env
        result = {"trial": self.state.trial, "updates": self.state.updates}
        if env is None or not self.cfg.eval_episodes:
            return result
        was_training = self.policy.training
        self.policy.eval()
        torch_rng = torch.get_rng_state()
        rng = np.random.default_rng([self.cfg.seed, 7919, self.state.trial])
        try:
            self._evaluate_directions(env, rng, result, directions)
        finally:
            torch.set_rng_state(torch_rng)
            self.policy.train(was_training)
        return result

    def _evaluate_directions(
        self, env: TrialEnv, rng: np.random.Generator, result: dict, directions: tuple[str, ...]
    ) -> None:
        with self.acting_actor():
            for d in directions:
                env.set_direction(d)
                wins = 0
                for e in range(self.cfg.eval_episodes):
                    obs = env.external_reset(seed=10_000 + e)
                    _, rewards = self.rollout(env, obs, self.cem[d].sample(rng), explore=False)
                    wins += int(env.end_trial(rewards))
                result[f"{d}_success"] = wins / self.cfg.eval_episodes

    # ---- the whole run -------------------------------------------------------------------------
    def run(self, progress: bool = True) -> LoopState:
        from tqdm.auto import tqdm

        cfg, st = self.cfg, self.state
        start = time.perf_counter() - st.wall_s
        if st.trial == 0 and not st.evals:
            self._log_eval(self.evaluate())
        bar = tqdm(total=cfg.total_trials, initial=st.trial, desc="ariel-finetune", unit="trial", disable=not progress)
        try:
            while st.trial < cfg.total_trials:
                row = self.run_trial()
                st.wall_s = time.perf_counter() - start
                self.logger.log("train", row, st.trial)
                if st.trial % cfg.eval_every == 0 or st.trial == cfg.total_trials:
                    self._log_eval(self.evaluate())
                    self.save_checkpoint()  # writes the loop state too
                else:
                    self._save_loop_state()
                bar.update(1)
                fwd, bwd = (f"{st.successes[d]}/{st.attempts[d]}" for d in (FORWARD, BACKWARD))
                bar.set_postfix(dir=st.direction[0], fwd=fwd, bwd=bwd, resets=st.interventions)
            if not st.evals or st.evals[-1]["trial"] != st.trial:  # the last trials came back with a resume
                self._log_eval(self.evaluate())
                self.save_checkpoint()
        finally:
            bar.close()
            self.logger.close()
        self.save_final()
        return st

    def _log_eval(self, result: dict) -> None:
        st = self.state
        result = {**result, "interventions": st.interventions, "env_steps": st.env_steps,
                  "continuing_average_reward": st.reward_sum / max(1, st.env_steps)}  # fmt: skip
        st.evals.append(result)
        self.logger.log("eval", result, st.trial)
        parts = [f"{k}={v:.2f}" for k, v in result.items() if isinstance(v, float)]
        log.info("eval at trial %d: %s", st.trial, " ".join(parts))
        print(f"[ariel-finetune] trial {st.trial}: " + " ".join(parts), flush=True)

    # ---- persistence ---------------------------------------------------------------------------
    def _save_loop_state(self) -> None:
        st = self.state
        st.cem = {d: q.state_dict() for d, q in self.cem.items()}
        st.rng = self.rng.bit_generator.state
        _atomic_write(self.out / LOOP_STATE, json.dumps(asdict(st)))

    def save_checkpoint(self) -> Path:
        st = self.state
        self.recorder.flush()
        ckpt = self.out / CHECKPOINTS / f"{st.trial:06d}"
        tmp = ckpt.with_name(ckpt.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        self._save_pretrained(tmp / "pretrained_model")
        blob = {"optimizer": self.optimizer.state_dict(), "torch_rng": torch.get_rng_state(), "trial": st.trial}
        if self.ema_actor is not None:
            blob["trained_actor"] = self.policy.actor.state_dict()
        torch.save(blob, tmp / "training_state.pt")
        shutil.rmtree(ckpt, ignore_errors=True)
        os.replace(tmp, ckpt)
        st.checkpoint_trial = st.trial
        _atomic_write(self.out / CHECKPOINTS / "last.txt", ckpt.name)
        self._save_loop_state()
        return ckpt

    def _save_pretrained(self, path: Path) -> None:
        """The policy with the found forward/backward embeddings under the target's task strings."""
        cfg = self.policy.config
        cfg.task_embeddings = {
            **cfg.task_embeddings,
            **{self.descriptions[d]: self.deployed_z(d).tolist() for d in (FORWARD, BACKWARD)
               if self.descriptions[d] not in cfg.tasks},
        }  # fmt: skip
        with self.acting_actor():
            self.policy.save_pretrained(path)
        self.pre.save_pretrained(path)
        self.post.save_pretrained(path)

    def save_final(self) -> Path:
        from .plots import plot_run

        self.recorder.flush()
        path = self.out / "final" / "pretrained_model"
        shutil.rmtree(path, ignore_errors=True)
        self._save_pretrained(path)
        summary = self.summary()
        _atomic_write(self.out / "summary.json", json.dumps(summary, indent=2))
        plot_run(self.state, self.out)
        return path

    def summary(self) -> dict:
        st = self.state
        first, last = (st.evals[0], st.evals[-1]) if st.evals else ({}, {})
        return {
            "target_task": self.descriptions[FORWARD],
            "reset_task": self.descriptions[BACKWARD],
            "trials": st.trial,
            "env_steps": st.env_steps,
            "updates": st.updates,
            "interventions": st.interventions,
            "scheduled_resets": st.scheduled_resets,
            "unscheduled_resets": st.unscheduled_resets,
            "training_success": {d: st.successes[d] / max(1, st.attempts[d]) for d in (FORWARD, BACKWARD)},
            "eval_before": {k: v for k, v in first.items() if k.endswith("_success")},
            "eval_after": {k: v for k, v in last.items() if k.endswith("_success")},
            "deployed_policy_evaluation": float(np.mean([e.get("forward_success", 0.0) for e in st.evals]))
            if st.evals
            else None,
            "continuing_average_reward": st.reward_sum / max(1, st.env_steps),
            "z_forward_task": self.tasks[int(np.argmax(self.deployed_z(FORWARD)))],
            "z_backward_task": self.tasks[int(np.argmax(self.deployed_z(BACKWARD)))],
            "wall_s": st.wall_s,
        }

    def _last_checkpoint(self) -> Path | None:
        marker = self.out / CHECKPOINTS / "last.txt"
        if not marker.exists():
            return None
        return self.out / CHECKPOINTS / marker.read_text().strip()

    def _resume(self, ckpt: Path | None, saved: dict) -> None:
        st = LoopState(**saved)
        if ckpt is not None:
            try:  # tensors and plain containers only: a checkpoint from elsewhere cannot run code here
                blob = torch.load(ckpt / "training_state.pt", weights_only=True, map_location=self.cfg.device)
            except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError) as e:  # torn, foreign or hostile
                first = (str(e).strip().splitlines() or [""])[0][:160]
                raise FinetuneError(
                    f"{ckpt / 'training_state.pt'} is not a checkpoint this can load ({type(e).__name__}: {first}): remove "
                    f"{ckpt} and write an earlier checkpoint's name into {self.out / CHECKPOINTS / 'last.txt'}"
                ) from None
            self.optimizer.load_state_dict(blob["optimizer"])
            torch.set_rng_state(blob["torch_rng"])
            if self.ema_actor is not None:  # the networks just loaded hold the averaged actor
                if "trained_actor" not in blob:
                    raise FinetuneError(f"{ckpt} was written without --actor_ema: resume with the run's own settings")
                self.policy.actor.load_state_dict(blob["trained_actor"])
            elif "trained_actor" in blob:
                raise FinetuneError(f"{ckpt} was written with --actor_ema: resume with the run's own settings")
        for d, q in self.cem.items():
            if d in st.cem:
                q.load_state_dict(st.cem[d])
        if st.rng:
            self.rng.bit_generator.state = st.rng
        self.state = st
        # The buffer comes back from the dataset; trajectories recorded after the last loop-state write
        # (killed in between) get their bookkeeping replayed.
        for i, (frames, z, backward, external, success) in enumerate(self.recorder.trajectories(self.obs_keys)):
            self.buffer.add_trajectory(frames, z, backward)
            if i >= st.trial:
                d = BACKWARD if backward else FORWARD
                scheduled = i % self.cfg.external_reset_every == 0
                reason = ("scheduled" if scheduled else "unscheduled") if external else None
                self._bookkeep(d, z, success, reason, list(frames[REWARD]))
        self._save_loop_state()  # with the replayed trials (a run that ends now must leave them on disk)
        # Pending trajectories stay pending (they are safe on disk): the next append takes them along, so
        # the first new trial does not wait for one.
        # The scene itself was lost with the process: a person sets it up again (not counted as a trial),
        # unless the next trial starts with a scheduled reset anyway.
        if self.state.trial % self.cfg.external_reset_every:
            self.env.set_direction(self.state.direction)
            self.env.external_reset()
            self.state.unscheduled_resets += 1
        print(f"[ariel-finetune] resumed at trial {self.state.trial} (networks from trial "
              f"{self.state.checkpoint_trial}, {len(self.buffer)} online frames)", flush=True)  # fmt: skip


def _batched(obs: dict) -> dict:
    out = {}
    for k, v in obs.items():
        if isinstance(v, dict):
            out[k] = {kk: np.asarray(vv)[None] for kk, vv in v.items()}
        else:
            out[k] = np.asarray(v)[None]
    return out


def _env_value(obs: dict, key: str) -> np.ndarray:
    if key == "observation.state":
        return obs["agent_pos"]
    if key == "observation.environment_state":
        return obs["environment_state"]
    camera = key.removeprefix("observation.images.")
    return obs["pixels"][camera]


def _jsonable(cfg: FinetuneConfig) -> dict:
    import draccus

    try:
        return json.loads(json.dumps(draccus.encode(cfg), default=str))
    except Exception:  # noqa: BLE001 - the saved copy is for people; never fail a run over it
        return {"repr": repr(cfg)}


class _MetricsLogger:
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
            self.wandb = wandb.init(project="lerobot-ariel", dir=str(out), config=_jsonable(cfg), resume="allow")

    def log(self, kind: str, row: dict, step: int) -> None:
        self.file.write(json.dumps({"kind": kind, **row}) + "\n")
        self.file.flush()
        numeric = {f"{kind}/{k}": float(v) for k, v in row.items() if isinstance(v, (int, float, bool))}
        if self.tb is not None:
            for k, v in numeric.items():
                self.tb.add_scalar(k, v, step)
        if self.wandb is not None:
            self.wandb.log(numeric, step=step)

    def close(self) -> None:
        self.file.close()
        if self.tb is not None:
            self.tb.close()
        if self.wandb is not None:
            self.wandb.finish()
