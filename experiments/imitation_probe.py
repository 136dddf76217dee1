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

    python benchmarks/imitation_probe.py --policy /tmp/offline_wp/train/checkpoints/last/pretrained_model \
        --prior /tmp/prior_wp --task lego_in_pot --z-task "put the teddy bear in the tray"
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


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", type=Path, required=True, help="an offline ariel pretrained_model directory")
    p.add_argument("--prior", type=Path, required=True, help="the prior LeRobotDataset it was trained on")
    p.add_argument("--task", default="lego_in_pot", help="the new forward task")
    p.add_argument("--z-task", required=True, help="task description whose one-hot vector is the policy's z")
    p.add_argument("--train-states", type=int, default=30)
    p.add_argument("--test-states", type=int, default=40)
    p.add_argument("--samples", type=int, default=8, help="exploratory trials per train state")
    p.add_argument("--param-noise", type=float, default=0.1, help="weight noise, relative to each tensor's std")
    p.add_argument("--steps", type=int, default=2000, help="actor updates per imitation run")
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--anchor", type=float, default=1.0, help="weight of the pull to the offline actor's mean")
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args()


class Probe:
    def __init__(self, args: argparse.Namespace):
        from lerobot.configs.policies import PreTrainedConfig

        from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig
        from lerobot_ariel.online.config import DatasetSpec, FinetuneConfig
        from lerobot_ariel.online.finetune import Finetuner

        self.args = args
        self._tmp = tempfile.TemporaryDirectory()
        pc = PreTrainedConfig.from_pretrained(args.policy)
        pc.pretrained_path = args.policy
        cfg = FinetuneConfig(env=ArielWidowXEnvConfig(task=args.task), policy=pc, eval_episodes=0,
                             output_dir=Path(self._tmp.name) / "probe", prior=DatasetSpec(root=args.prior),
                             seed=args.seed)  # fmt: skip
        self.ft = Finetuner(cfg)
        matches = [i for i, t in enumerate(self.ft.tasks) if t == args.z_task]
        if not matches:
            raise SystemExit(f"--z-task {args.z_task!r} is not one of the policy's tasks: {self.ft.tasks}")
        self.z = np.eye(self.ft.z_dim, dtype=np.float32)[matches[0]]
        self.offline_actor = copy.deepcopy(self.ft.policy.actor).eval()
        self.offline_state = copy.deepcopy(self.ft.policy.state_dict())
        self.columns = pc.next_observations == "columns"

    def trial(self, seed: int, explore: bool) -> tuple[dict, bool]:
        env = self.ft.env
        obs = env.external_reset(seed=seed)
        frames, rewards = self.ft.rollout(env, obs, self.z, explore=explore)
        return frames, bool(env.end_trial(rewards))

    def success(self, seeds: list[int]) -> float:
        self.ft.policy.eval()
        return float(np.mean([self.trial(s, explore=False)[1] for s in seeds]))

    def buffer(self, n_frames: int):
        from lerobot_ariel.online.buffer import OnlineBuffer

        return OnlineBuffer(dict(self.ft.buffer.shapes), self.ft.z_dim, max(n_frames, 1))

    def explore(self, seeds: list[int], mode: str) -> tuple[list[tuple[int, dict]], list[dict]]:
        """(start state, frames) of the successful trials, and the frames of every trial."""
        actor, gen = self.ft.policy.actor, torch.Generator().manual_seed(self.args.seed)
        wins, visited = [], []
        self.ft.policy.eval()
        for s in seeds:
            for _ in range(self.args.samples):
                if mode == "param":
                    with torch.no_grad():
                        for p, p0 in zip(actor.parameters(), self.offline_actor.parameters(), strict=True):
                            scale = p0.std() if p0.numel() > 1 else 1.0
                            p.copy_(p0 + self.args.param_noise * scale * torch.randn(p.shape, generator=gen))
                frames, ok = self.trial(s, explore=mode == "white")
                actor.load_state_dict(self.offline_actor.state_dict())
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
        pol.train()
        for _ in range(a.steps):
            part = wins.gather(pool[rng.choice(len(pool), a.batch_size, p=p / p.sum())])
            batch = self.ft.pre(to_policy_batch([part], self.ft.obs_keys, next_columns=self.columns))
            mean, log_std = pol.actor(*pol._inputs(batch, step=0))
            loss = -gaussian_log_prob(batch["action"], mean, log_std).mean()
            if a.anchor:
                other = self.ft.pre(to_policy_batch([seen.sample(a.batch_size, rng)], self.ft.obs_keys,
                                                    next_columns=self.columns))  # fmt: skip
                inputs = pol._inputs(other, step=0)
                mean2, log_std2 = pol.actor(*inputs)
                with torch.no_grad():
                    target, _ = self.offline_actor(*inputs)
                loss = loss - a.anchor * gaussian_log_prob(target, mean2, log_std2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()


def main() -> None:
    args = parse_args()
    start = time.perf_counter()
    probe = Probe(args)
    train = list(range(5_000, 5_000 + args.train_states))
    test = list(range(7_000, 7_000 + args.test_states))
    probe.ft.policy.eval()
    base = {s: probe.trial(s, explore=False)[1] for s in train}
    hard = [s for s, ok in base.items() if not ok]
    base_test = probe.success(test)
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
    results = []
    for name, (trajs, weights, seen) in sources.items():
        if not trajs:
            results.append((name, 0, float("nan"), float("nan")))
            continue
        probe.imitate(trajs, weights, seen)
        results.append((name, len(trajs), probe.success(train), probe.success(test)))
        print(f"imitation of {name}: train {results[-1][2]:.2f}, test {results[-1][3]:.2f}", flush=True)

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
