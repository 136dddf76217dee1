"""ARIEL's online phase, Algorithm 1 of the paper, top to bottom.

    1  offline: an ariel policy trained on the prior data (lerobot-train), loaded here
    2  q_f, q_b <- Gaussian mixtures fitted on the prior data's task vectors          (_init_cem)
    3  for trial = 0, 1, ...                                                            (run)
    4      reset: a person's external reset every N trials or when the scene needs it,
              else the arm only                                  (practice.ResetFreeRule.start_trial)
    5      z ~ q_d for the current direction d                                          (run_trial)
    6      roll out M steps of pi(a | s, z), reward from d's task          (practice.rollout)
    7      store the trajectory (online data, replay buffer)
    8      add z to d's success window if the trial succeeded; every K trials refit q_d on
              the window's successful z's                                 (TaskEmbeddingCEM.record)
    9      switch direction if the trial succeeded             (practice.ResetFreeRule.next_direction)
   10      AWAC updates on prior + online batches                                       (train)

The paper's baselines are configurations of this loop, not copies of it: what a method changes (the task
vectors of line 2, who runs a direction's trials, what else trains) lives beside its own code, called through
``methods.OnlineMethod``: a fixed task vector per direction instead of CEM (``--method=fixed_task``: Multi-task
RL, the oracle, AWAC from scratch with ``--from_scratch``), and R3L's perturbation agent running the backward
trials (``--method=r3l``, ``r3l.py``).

Around it, and kept out of the way: the run's files and resume (``run_state.py``), metrics, summary
and plots (``metrics.py``), the optional acting-actor variants (``actors.py``), the online dataset
(``recorder.py``), the replay buffer (``buffer.py``).

Crash safety: each trajectory is on disk as soon as it ends; the loop state is written atomically after
every trial; networks and optimiser are checkpointed every ``eval_every`` trials. ``--resume=true``
reloads the last checkpoint, rebuilds the replay buffer from the online data and replays the
bookkeeping of trials recorded after the last loop-state write.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from ..dataset_schema import BACKWARD, DIRECTIONS, FORWARD, REWARD, SIM_ROBOT_TYPE, TASK_EMBEDDING
from ..ownership import folder_lock
from ..practice import (
    SCHEDULED,
    UNSCHEDULED,
    ResetFreeRule,
    evaluate,
    evaluation_layouts,
    failures_in_a_row,
    rollout,
)
from ..trial_envs import TrialEnv
from .actors import ActorVariants
from .buffer import OnlineBuffer, load_prior, prior_sample, to_policy_batch
from .config import FinetuneConfig, FinetuneError
from .methods import make_method
from .metrics import MetricsLogger, summary
from .recorder import TrajectoryRecorder, online_features
from .run_state import ONLINE_DATA, LoopState, RunDir
from .worlds import make_worlds

__all__ = ["FinetuneError", "Finetuner", "LoopState"]


class Finetuner:
    def __init__(self, cfg: FinetuneConfig, env: TrialEnv | None = None, eval_env: TrialEnv | None = None):
        """Set-up (below); whatever fails on the way releases what it took: the run folder, a robot, envs."""
        self.env = self.eval_env = self._owner = None
        try:
            self._set_up(cfg, env, eval_env)
        except BaseException:
            self.close(tidy=True)
            raise

    def _set_up(self, cfg: FinetuneConfig, env: TrialEnv | None, eval_env: TrialEnv | None) -> None:
        """The steps in order; each takes what the ones before it built."""
        self._claim_run_folder(cfg)  # a second ariel-finetune on it is refused before it touches anything
        ckpt = self._load_policy()  # line 1
        self._open_worlds(env, eval_env)
        self._load_data()
        saved = self.run_dir.read_loop_state() if self.resuming else {}
        self._choose_task_vectors(saved)  # line 2
        self.optimizer = self.policy.config.get_optimizer_preset().build(self.policy.get_optim_params())
        self.actors = ActorVariants(self.policy, cfg.actor_ema, cfg.actor_anchor, self._offline_actor, cfg.device)
        if self.resuming:
            self._resume(ckpt, saved)
        else:
            self.run_dir.start(cfg)
            self._save_loop_state()  # from here on the run can be resumed
        self.logger = MetricsLogger(self.run_dir.out, cfg)

    def _claim_run_folder(self, cfg: FinetuneConfig) -> None:
        if cfg.policy is None or cfg.policy.pretrained_path is None:
            raise FinetuneError("give the offline policy: --policy.path=<checkpoint>/pretrained_model")
        if cfg.policy.type != "ariel":
            raise FinetuneError(f"--policy.path is a {cfg.policy.type!r} policy; ariel-finetune needs an ariel one")
        if cfg.output_dir is None:
            raise FinetuneError("give --output_dir (where the online data, checkpoints and plots go)")
        self.cfg = cfg
        self._owner = folder_lock(cfg.output_dir, f"the run folder {cfg.output_dir}").acquire()
        self.run_dir = RunDir(cfg.output_dir)
        self.rule = ResetFreeRule(cfg.external_reset_every)
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(cfg.seed)
        self.state = LoopState()
        self.resuming = self.run_dir.resuming(cfg.resume)

    def _load_policy(self) -> Path | None:
        """Line 1: the offline policy (or the last checkpoint's networks), --policy.* overrides applied."""
        from lerobot.policies.factory import make_pre_post_processors

        from ..policies.ariel.modeling_ariel import ARIELPolicy

        cfg = self.cfg
        ckpt = self._ckpt = self.run_dir.last_checkpoint() if self.resuming else None
        policy_dir = ckpt / "pretrained_model" if ckpt else Path(cfg.policy.pretrained_path)
        self.policy = ARIELPolicy.from_pretrained(policy_dir, config=cfg.policy).to(cfg.device)
        if cfg.from_scratch and ckpt is None:  # AWAC from scratch: the checkpoint's architecture, fresh weights
            self.policy = ARIELPolicy(self.policy.config).to(cfg.device)
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=str(policy_dir))
        self.tasks = list(self.policy.config.tasks)
        self.z_dim = len(self.tasks)
        self.obs_keys = [*self.policy.state_keys, *([self.policy.camera_key] if self.policy.camera_key else [])]
        self.image_size = self.policy.config.image_size or cfg.env.image_size
        return ckpt

    def _open_worlds(self, env: TrialEnv | None, eval_env: TrialEnv | None) -> None:
        """The training world and the evaluation's own, so the training scene is never disturbed."""
        if env is None:
            env, eval_env = make_worlds(self.cfg, _obs_type(self.policy), self.image_size)
        self.env, self.eval_env = env, eval_env
        self.descriptions = {d: self.env.task_description(d) for d in DIRECTIONS}

    def _load_data(self) -> None:
        """Prior transitions, the online replay buffer, the online dataset."""
        cfg = self.cfg
        self.prior, self.prior_columns = load_prior(cfg.prior, cfg.prior_fraction, self.tasks, self.obs_keys)
        target_known = all(self.descriptions[d] in self.tasks for d in DIRECTIONS)
        frac = cfg.prior_fraction if (target_known or not cfg.prior_only_for_known_target) else 0.0
        self.prior_batch = int(round(frac * cfg.batch_size)) if self.prior is not None else 0
        pc = self.policy.config  # Cal-QL's floor: every sampled frame carries its Monte-Carlo return
        returns = (pc.discount, pc.calql_horizon) if pc.calql_alpha else None
        if returns and self.prior is not None:
            self.prior.with_returns(*returns)
        self.buffer = OnlineBuffer({**{k: self._frame_shape(k) for k in self.obs_keys},
                                    "action": (self.policy.action_dim,)}, self.z_dim, returns=returns)  # fmt: skip
        self.recorder = TrajectoryRecorder(
            self.run_dir.out / ONLINE_DATA,
            f"local/ariel_online_{self.env.forward_task}",
            online_features(self.obs_keys, self.image_size, self.z_dim),
            self._task_table(),
            flush_every=cfg.dataset_flush_every,
            robot_type=getattr(getattr(self.env, "robot", None), "name", SIM_ROBOT_TYPE),  # widowx on the real arm
        )

    def _choose_task_vectors(self, saved: dict) -> None:
        """Line 2: CEM over z, one mixture per direction (a resumed run loads its saved ones), or a baseline's
        fixed task vectors (``methods.py``)."""
        self.method = make_method(self.cfg.method, self)
        self.cem = self.method.choosers(self, saved.get("cem", {}))

    # ---- Algorithm 1 ---------------------------------------------------------------------------
    def run(self, progress: bool = True) -> LoopState:
        from tqdm.auto import tqdm

        cfg, st = self.cfg, self.state
        self._owner.acquire()  # held from set-up to the run's end (a finished run frees its folder for the next)
        start = time.perf_counter() - st.wall_s
        if st.trial == 0 and not st.evals:
            self.logger.log_eval(st, self.evaluate())
        bar = tqdm(total=cfg.total_trials, initial=st.trial, desc="ariel-finetune", unit="trial", disable=not progress)
        try:
            while st.trial < cfg.total_trials:
                row = self.run_trial()
                st.wall_s = time.perf_counter() - start
                self.logger.log("train", row, st.trial)
                if st.trial % cfg.eval_every == 0 or st.trial == cfg.total_trials or st.trial in cfg.save_at:
                    self.logger.log_eval(st, self.evaluate())
                    self.save_checkpoint()  # writes the loop state too
                else:
                    self._save_loop_state()
                bar.update(1)
                fwd, bwd = (f"{st.successes[d]}/{st.attempts[d]}" for d in DIRECTIONS)
                bar.set_postfix(dir=st.direction[0], fwd=fwd, bwd=bwd, resets=st.interventions)
            if not st.evals or st.evals[-1]["trial"] != st.trial:  # the last trials came back with a resume
                self.logger.log_eval(st, self.evaluate())
                self.save_checkpoint()
        finally:
            bar.close()
            self.logger.close()
        self.save_final()
        self._owner.release()
        return st

    def close(self, tidy: bool = False) -> None:
        """Release the worlds (simulators closed, a robot parked, then its torque off), then the run folder
        (``tidy``, after a failed set-up: removed if nothing but its lock was written)."""
        try:
            for world in {id(w): w for w in (self.env, self.eval_env) if w is not None}.values():
                world.close()
        finally:
            if self._owner is not None:
                self._owner.release(tidy)

    def run_trial(self) -> dict:
        cfg, st = self.cfg, self.state
        d = st.direction
        obs, reason, cause = self.rule.start_trial(self.env, st.trial, d)  # line 4; cause: what a person fixes
        z = self.cem[d].sample(self.rng)  # line 5
        with self.actors.acting():  # line 6
            # s' kept after every action, the last one too: a label given at the trial's end reaches the critic
            explore = self.explores(st.trial, fresh_scene=reason is not None)
            frames, _, success = rollout(self.env, self._actor(z, explore, self._controller(d)), obs,
                                         cfg.trajectory_length, self.obs_keys, self.obs_keys)  # fmt: skip
        backward = d == BACKWARD  # line 7
        self.recorder.write(st.trial, frames, self.descriptions[d], z, backward, reason is not None)
        self.buffer.add_trajectory(frames, z, backward)
        row = self._bookkeep(d, z, success, reason, frames[REWARD], cause)  # lines 8-9
        if st.trial > cfg.warmup_trajectories and cfg.updates_per_trajectory:  # line 10
            row.update(self.train(cfg.updates_per_trajectory))
        return row

    def explores(self, trial: int, fresh_scene: bool = False) -> bool:
        """Whether the next training trial, number ``trial``, samples its actions (True) or acts with the actor's
        mean; ``fresh_scene``: it starts with an external reset (``--explore_after_failures`` reads the history)."""
        cfg = self.cfg
        if cfg.explore or (cfg.explore_warmup and trial < cfg.warmup_trajectories):
            return True
        retries = cfg.explore_after_failures
        return bool(retries) and not fresh_scene and failures_in_a_row(self.state.history) >= retries

    def _bookkeep(self, d: str, z: np.ndarray, success: bool, reason: str | None, rewards: np.ndarray,
                  cause: str | None = None) -> dict:  # fmt: skip
        """Counters, CEM and direction after one trial: the same code replays trials on --resume."""
        st = self.state
        st.scheduled_resets += reason == SCHEDULED
        st.unscheduled_resets += reason == UNSCHEDULED
        refit = self.cem[d].record(z, success)
        st.attempts[d] += 1
        st.successes[d] += int(success)
        st.env_steps += len(rewards)
        st.reward_sum += float(np.sum(rewards))
        row = {"trial": st.trial, "direction": d, "success": bool(success), "refit": refit,
               "external_reset": reason or "", "reset_cause": cause or "", "interventions": st.interventions,
               "z_task": self.tasks[int(np.argmax(z))]}  # fmt: skip
        st.history.append(row)
        st.direction = self.rule.next_direction(d, success or self.method.alternates)
        st.trial += 1
        return dict(row)

    def train(self, steps: int) -> dict:
        """AWAC updates on batches of prior transitions (z = their task one-hot) and online ones (their z)."""
        cfg = self.cfg
        online_batch = cfg.batch_size - self.prior_batch
        if online_batch and self.buffer.num_transitions == 0:  # prior-only updates need no online data
            return {}
        self.policy.train()
        info = {}
        grad_clip = self.policy.config.grad_clip_norm
        for _ in range(steps):
            batch = self.next_batch(online_batch)
            loss, info = self.policy.forward(batch, anchor=self.actors.anchor, anchor_weight=cfg.actor_anchor)
            self.optimizer.zero_grad()
            loss.backward()
            if grad_clip:
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), grad_clip)
            self.optimizer.step()
            self.policy.update()  # Polyak target critics
            self.actors.after_update()
            info.update(self.method.after_update(self))
            self.state.updates += 1
        keys = ("critic_loss", "policy_loss", "q1", "advantage", "perturbation_novelty", "calql_penalty")
        return {k: info[k] for k in keys if k in info}

    def next_batch(self, online_batch: int) -> dict:
        """One preprocessed training batch: ``online_batch`` online transitions and the rest prior ones."""
        parts = [self.buffer.sample(online_batch, self.rng, where=self.method.learns_from)] if online_batch else []
        if self.prior_batch:
            parts.append(prior_sample(self.prior, self.prior_batch, self.rng, self.z_dim, self.prior_columns))
        raw = to_policy_batch(parts, self.obs_keys, next_columns=self.policy.config.next_observations == "columns")
        batch = self.pre(raw)
        if "mc_return" in raw:  # Cal-QL's floor: LeRobot's processors pass on only the keys they know
            batch["mc_return"] = raw["mc_return"].to(batch[REWARD].device)
        return batch

    def evaluate(self, directions: tuple[str, ...] = DIRECTIONS) -> dict:
        """Episodic evaluation of the forward and backward controllers as deployed: each episode's z drawn
        from the direction's current mixture, from a generator of its own (the run's streams are untouched)."""
        result = {"trial": self.state.trial, "updates": self.state.updates}
        if self.eval_env is None or not self.cfg.eval_episodes:
            return result
        was_training = self.policy.training
        self.policy.eval()
        torch_rng = torch.get_rng_state()
        rng = np.random.default_rng([self.cfg.seed, 7919, self.state.trial])
        try:
            with self.actors.acting():
                result.update(evaluate(self.eval_env,
                                       lambda d: self._actor(self.cem[d].sample(rng), False, self._controller(d)),
                                       self.cfg.eval_episodes, self.cfg.trajectory_length, directions,
                                       evaluation_layouts(self.cfg.seed)))  # fmt: skip
        finally:
            torch.set_rng_state(torch_rng)
            self.policy.train(was_training)
        return result

    def _controller(self, d: str):
        return self.method.controller(self.policy, d)

    def _actor(self, z: np.ndarray, explore: bool, policy=None):
        return lambda obs: self.act(obs, z, explore, policy)

    def act(self, obs: dict, z: np.ndarray, explore: bool, policy=None) -> np.ndarray:
        from lerobot.envs.utils import preprocess_observation

        batch = preprocess_observation(_batched(obs))
        batch[TASK_EMBEDDING] = torch.from_numpy(np.asarray(z, np.float32))[None]
        action = (policy or self.policy).select_action(self.pre(batch), sample=explore)
        return self.post(action)[0].cpu().numpy().astype(np.float32)

    def deployed_z(self, d: str) -> np.ndarray:
        return self.cem[d].deployed()

    # ---- set-up --------------------------------------------------------------------------------
    def _frame_shape(self, key: str) -> tuple[int, ...]:
        shape = tuple(self.policy.config.input_features[key].shape)
        if key == self.policy.camera_key:
            c, h, w = shape
            return (h, w, c)
        return shape

    def _task_table(self) -> dict:
        registry = getattr(getattr(self.env, "env", None), "registry", None)
        if registry is None:
            return {}
        return {k: v for k, v in registry.to_dict().items() if k in self.descriptions.values()}

    def _offline_actor(self):
        """The actor the run started from (on resume the loaded networks are a checkpoint's)."""
        from ..policies.ariel.modeling_ariel import ARIELPolicy

        if self._ckpt is None:  # the networks just loaded are the offline ones
            import copy

            return copy.deepcopy(self.policy.actor)
        with torch.random.fork_rng():  # building it draws initial weights: keep the run's random stream
            return ARIELPolicy.from_pretrained(Path(self.cfg.policy.pretrained_path), config=self.cfg.policy).actor

    # ---- persistence ---------------------------------------------------------------------------
    def _save_loop_state(self) -> None:
        st = self.state
        st.cem = {d: q.state_dict() for d, q in self.cem.items()}
        st.rng = self.rng.bit_generator.state
        self.run_dir.write_loop_state(st)

    def save_checkpoint(self) -> Path:
        self.recorder.flush()
        blob = {"optimizer": self.optimizer.state_dict(), "torch_rng": torch.get_rng_state(),
                "trial": self.state.trial, **self.actors.training_state(),
                **self.method.state_dict()}  # fmt: skip
        ckpt = self.run_dir.write_checkpoint(self.state.trial, self._save_policy, blob)
        self.state.checkpoint_trial = self.state.trial
        self._save_loop_state()
        return ckpt

    def _save_policy(self, path: Path) -> None:
        """The acting policy with the found forward/backward embeddings under the target's task strings."""
        cfg = self.policy.config
        # the found z under each task string (it wins over a one-hot reserved offline)
        if self.method.saves_found_z:
            found = {self.descriptions[d]: self.deployed_z(d).tolist() for d in DIRECTIONS}
            cfg.task_embeddings = {**cfg.task_embeddings, **found}
        with self.actors.acting() as policy:
            policy.save_pretrained(path)
        self.pre.save_pretrained(path)
        self.post.save_pretrained(path)

    def save_final(self) -> Path:
        from .plots import plot_run

        self.recorder.flush()
        path = self.run_dir.write_final(self._save_policy, self.summary())
        plot_run(self.state, self.run_dir.out)
        return path

    def summary(self) -> dict:
        deployed = {d: self.tasks[int(np.argmax(self.deployed_z(d)))] for d in DIRECTIONS}
        return summary(self.state, self.descriptions, deployed)

    def _resume(self, ckpt: Path | None, saved: dict) -> None:
        st = LoopState(**saved)
        if ckpt is not None:
            blob = self.run_dir.read_training_state(ckpt, self.cfg.device)
            self.optimizer.load_state_dict(blob["optimizer"])
            torch.set_rng_state(blob["torch_rng"])
            self.actors.load_training_state(blob, ckpt)
            self.method.load_state_dict(blob, ckpt)
        for d, q in self.cem.items():
            if d in st.cem:
                try:
                    q.load_state_dict(st.cem[d])
                except (ValueError, KeyError) as e:
                    raise FinetuneError(f"{self.run_dir.out}: {e}; resume with the run's own --method") from None
        if st.rng:
            self.rng.bit_generator.state = st.rng
        self.state = st
        # The buffer comes back from the online data; trials recorded after the last loop-state write
        # (killed in between) get their bookkeeping replayed.
        for i, (frames, z, backward, external, success) in enumerate(self.recorder.trajectories(self.obs_keys)):
            self.buffer.add_trajectory(frames, z, backward)
            if i >= st.trial:
                reason = (SCHEDULED if self.rule.is_scheduled(i) else UNSCHEDULED) if external else None
                self._bookkeep(BACKWARD if backward else FORWARD, z, success, reason, frames[REWARD])
        self._save_loop_state()  # with the replayed trials (a run that ends now must leave them on disk)
        # Pending trajectories stay pending (safe on disk): the next append takes them along. The scene
        # was lost with the process: a person sets it up again (not a trial), unless a scheduled reset is next.
        if not self.rule.is_scheduled(self.state.trial):
            self.env.set_direction(self.state.direction)
            self.env.external_reset()
            self.state.unscheduled_resets += 1
        print(f"[ariel-finetune] resumed at trial {self.state.trial} (networks from trial "
              f"{self.state.checkpoint_trial}, {len(self.buffer)} online frames)", flush=True)  # fmt: skip


def _obs_type(policy) -> str:
    """The env observation type that gives the policy its inputs."""
    if not policy.camera_key:
        return "state"
    return "pixels_state" if "observation.environment_state" in policy.state_keys else "pixels_agent_pos"


def _batched(obs: dict) -> dict:
    return {k: {kk: np.asarray(vv)[None] for kk, vv in v.items()} if isinstance(v, dict) else np.asarray(v)[None]
            for k, v in obs.items()}  # fmt: skip
