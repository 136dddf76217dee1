"""Can an offline ariel policy be improved by imitating its own successful trials on a new task?

A controlled probe of the online phase's actor update, without CEM, the critic or the reset-free loop:

1. The policy's mean action is rolled out from a fixed set of start layouts ("train" states) and a
   disjoint set ("test" states); the train states where it fails are the "hard" ones.
2. Exploration: from every train state, ``--samples`` trials with white Gaussian action noise (the
   actor's own std, as ariel-finetune samples) and with parameter-space noise (one perturbed copy of
   the actor per trial, its mean actions; Plappert et al. 2018). How often each succeeds, overall and
   from the hard states, says whether exploration finds successes the update could learn from.
3. Imitation: the actor is trained (Adam, ``--steps``) to maximise the log-likelihood of the actions of
   successful trials, optionally anchored to the offline actor's mean on every visited state, and the
   mean policy is evaluated again on the train and the test states. Data sources: all successes, the
   successes from hard states only, all successes weighted by the inverse of their start state's
   success rate (an oracle advantage), and the parameter-noise successes.

If none of these lifts the train-state success, no advantage weighting of the online data will: the
weights can at best pick the successful actions, which is what the probe hands the actor directly.
``--bc_control`` adds a control row: the actor fitted to every white-noise trial, successful or not.

The set-up is ariel-finetune's (``FinetuneConfig.build`` + ``Finetuner``: the policy, its processors, the
sim, ``act``); trials are ``practice.rollout``, success rates ``practice.evaluate`` (start layout ``s`` is
the external reset seeded with ``s``).

    python benchmarks/learning/imitation_probe.py --policy /tmp/offline_wp/train/checkpoints/last/pretrained_model \
        --prior /tmp/prior_wp --task lego_in_pot --z_task "put the teddy bear in the tray"
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

TRAIN_SEEDS, TEST_SEEDS = 5_000, 7_000  # first start layout of each set


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", type=Path, required=True, help="an offline ariel pretrained_model directory")
    p.add_argument("--prior", type=Path, required=True, help="the prior LeRobotDataset it was trained on")
    p.add_argument("--task", default="lego_in_pot", help="the new forward task")
    p.add_argument("--z_task", required=True, help="task description whose one-hot vector is the policy's z")
    p.add_argument("--train_states", type=int, default=30)
    p.add_argument("--test_states", type=int, default=40)
    p.add_argument("--samples", type=int, default=8, help="exploratory trials per train state")
    p.add_argument("--param_noise", type=float, default=0.1, help="weight noise, relative to each tensor's std")
    p.add_argument("--steps", type=int, default=2000, help="actor updates per imitation run")
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--anchor", type=float, default=1.0, help="weight of the pull to the offline actor's mean")
    p.add_argument("--batch_size", type=int, default=128)
    p.add_argument("--trajectory_length", type=int, default=40, help="steps per trial (ariel-finetune's M)")
    p.add_argument("--bc_control", action="store_true", help="also imitate every white-noise trial (a control)")
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args()


class Probe:
    def __init__(self, args: argparse.Namespace):
        from lerobot_ariel.online.config import FinetuneConfig
        from lerobot_ariel.online.finetune import Finetuner

        self.args = args
        self._tmp = tempfile.TemporaryDirectory()
        cfg = FinetuneConfig.build(args.policy, args.task, Path(self._tmp.name) / "probe", prior_root=args.prior,
                                   eval_episodes=0, trajectory_length=args.trajectory_length,
                                   seed=args.seed)  # fmt: skip
        self.ft = Finetuner(cfg)
        if args.z_task not in self.ft.tasks:
            raise SystemExit(f"--z_task {args.z_task!r} is not one of the policy's tasks: {self.ft.tasks}")
        self.z = np.eye(self.ft.z_dim, dtype=np.float32)[self.ft.tasks.index(args.z_task)]
        self.offline = copy.deepcopy(self.ft.policy).eval().requires_grad_(False)
        self.offline_state = copy.deepcopy(self.ft.policy.state_dict())
        self.columns = self.ft.policy.config.next_observations == "columns"

    def act(self, explore: bool):
        return lambda obs: self.ft.act(obs, self.z, explore)

    def trial(self, seed: int, explore: bool) -> tuple[dict, bool]:
        """One trial from start layout ``seed``: (its frames, success)."""
        from lerobot_ariel.dataset_schema import FORWARD
        from lerobot_ariel.practice import rollout

        env = self.ft.env
        env.set_direction(FORWARD)
        obs = env.external_reset(seed=seed)
        frames, _, success = rollout(env, self.act(explore), obs, self.ft.cfg.trajectory_length, self.ft.obs_keys)
        return frames, bool(success)

    def success(self, first_seed: int, n: int) -> float:
        """The mean policy's success from start layouts ``first_seed`` .. ``first_seed + n - 1``."""
        from lerobot_ariel.dataset_schema import FORWARD
        from lerobot_ariel.practice import evaluate

        self.ft.policy.eval()
        result = evaluate(self.ft.env, lambda d: self.act(explore=False), n, self.ft.cfg.trajectory_length,
                          (FORWARD,), first_seed=first_seed)  # fmt: skip
        return result[f"{FORWARD}_success"]

    def buffer(self, n_frames: int):
        from lerobot_ariel.online.buffer import OnlineBuffer

        return OnlineBuffer(dict(self.ft.buffer.shapes), self.ft.z_dim, max(n_frames, 1))

    def explore(self, seeds: list[int], mode: str) -> tuple[list[tuple[int, dict]], list[dict]]:
        """(start state, frames) of the successful trials, and the frames of every trial."""
        actor, offline = self.ft.policy.actor, self.offline.actor
        gen = torch.Generator().manual_seed(self.args.seed)
        wins, visited = [], []
        self.ft.policy.eval()
        for s in seeds:
            for _ in range(self.args.samples):
                if mode == "param":
                    with torch.no_grad():
                        for p, p0 in zip(actor.parameters(), offline.parameters(), strict=True):
                            scale = p0.std() if p0.numel() > 1 else 1.0
                            p.copy_(p0 + self.args.param_noise * scale * torch.randn(p.shape, generator=gen))
                frames, ok = self.trial(s, explore=mode == "white")
                actor.load_state_dict(offline.state_dict())
                visited.append(frames)
                if ok:
                    wins.append((s, frames))
        return wins, visited

    def imitate(self, trajectories: list[dict], weights: list[float], visited: list[dict]) -> None:
        from lerobot_ariel.online.buffer import to_policy_batch
        from lerobot_ariel.policies.ariel.awac_losses import gaussian_log_prob

        a, pol, T = self.args, self.ft.policy, self.ft.cfg.trajectory_length
        pol.load_state_dict(self.offline_state)
        wins, seen = self.buffer(T * len(trajectories)), self.buffer(T * len(visited))
        for f in trajectories:
            wins.add_trajectory(f, self.z, backward=False)
        for f in visited:
            seen.add_trajectory(f, self.z, backward=False)
        pool = wins.transition_indices()  # trajectories were added in order, T frames each
        p = np.repeat(np.asarray(weights, np.float64), T)[pool]
        rng = np.random.default_rng(a.seed)
        opt = torch.optim.Adam(pol.actor.parameters(), lr=a.lr)

        def batch(part):
            return self.ft.pre(to_policy_batch([part], self.ft.obs_keys, next_columns=self.columns))

        pol.train()
        for _ in range(a.steps):
            b = batch(wins.gather(pool[rng.choice(len(pool), a.batch_size, p=p / p.sum())]))
            mean, log_std = pol.action_distribution(b)
            loss = -gaussian_log_prob(b["action"], mean, log_std).mean()
            if a.anchor:
                other = batch(seen.sample(a.batch_size, rng))
                mean2, log_std2 = pol.action_distribution(other)
                target, _ = self.offline.action_distribution(other)
                loss = loss - a.anchor * gaussian_log_prob(target, mean2, log_std2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()


def main() -> None:
    args = parse_args()
    import datasets

    datasets.disable_progress_bars()
    start = time.perf_counter()
    probe = Probe(args)
    train = list(range(TRAIN_SEEDS, TRAIN_SEEDS + args.train_states))
    base = {s: probe.success(s, 1) > 0 for s in train}
    hard = [s for s, ok in base.items() if not ok]
    base_test = probe.success(TEST_SEEDS, args.test_states)
    print(f"offline mean policy: train states {np.mean(list(base.values())):.2f}, test states {base_test:.2f}; "
          f"{len(hard)} hard train states", flush=True)  # fmt: skip

    rows = []
    explored = {}
    for mode in ("white", "param"):
        wins, visited = probe.explore(train, mode)
        explored[mode] = (wins, visited)
        from_hard = sum(s in hard for s, _ in wins)
        rows.append((mode, len(wins), len(train) * args.samples, from_hard, len(hard) * args.samples))
        print(f"exploration {mode}: {len(wins)}/{len(train) * args.samples} trials succeed, "
              f"{from_hard}/{len(hard) * args.samples} from hard states", flush=True)  # fmt: skip

    wins, visited = explored["white"]
    rate = {s: max(1, sum(w == s for w, _ in wins)) / args.samples for s in train}
    sources = {
        "white-noise successes": ([f for _, f in wins], [1.0] * len(wins), visited),
        "white-noise successes from hard states": (
            [f for s, f in wins if s in hard], [1.0] * sum(s in hard for s, _ in wins), visited),
        "white-noise successes, weight 1 / start-state success rate": (
            [f for _, f in wins], [1.0 / rate[s] for s, _ in wins], visited),
        "parameter-noise successes": (
            [f for _, f in explored["param"][0]], [1.0] * len(explored["param"][0]), explored["param"][1]),
    }  # fmt: skip
    if args.bc_control:
        sources["every white-noise trial (control)"] = (visited, [1.0] * len(visited), visited)
    results = []
    for name, (trajs, weights, seen) in sources.items():
        if not trajs:
            results.append((name, 0, float("nan"), float("nan")))
            continue
        probe.imitate(trajs, weights, seen)
        results.append((name, len(trajs), probe.success(TRAIN_SEEDS, len(train)),
                        probe.success(TEST_SEEDS, args.test_states)))  # fmt: skip
        print(f"imitation of {name}: train {results[-1][2]:.2f}, test {results[-1][3]:.2f}", flush=True)
    probe.ft.env.close()

    print()
    print(f"| exploration | successful trials | from the {len(hard)} hard train states |")
    print("|---|---:|---:|")
    for mode, n, total, nh, total_h in rows:
        print(f"| {mode} | {n}/{total} | {nh}/{total_h} |")
    print()
    print(f"| actor trained on | trajectories | train states (offline {np.mean(list(base.values())):.2f}) "
          f"| test states (offline {base_test:.2f}) |")  # fmt: skip
    print("|---|---:|---:|---:|")
    for name, n, tr, te in results:
        print(f"| {name} | {n} | {tr:.2f} | {te:.2f} |")
    print(f"\n{args.train_states} train / {args.test_states} test states, {args.samples} samples each, "
          f"{args.steps} updates at lr {args.lr}, anchor {args.anchor}, seed {args.seed}; "
          f"{(time.perf_counter() - start) / 60:.1f} min")  # fmt: skip


if __name__ == "__main__":
    main()
