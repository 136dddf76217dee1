"""Whether and why an ariel-finetune run's gradient updates help: the run beside CEM alone, and its critic's signal.

ARIEL's online phase improves in two ways at once: CEM narrows q_f and q_b onto task vectors that work, and
AWAC updates the actor and critics. A run with ``--updates_per_trajectory=0`` (CEM alone, the same seed, so
the same layouts and the same trials until the first update) tells them apart. For the run with updates this
reads every policy it saved (the offline one it started from, each checkpoint, the final one) and, on the
run's own online data, measures what AWAC's actor update is driven by:

- calibration: each critic ensemble's Q of the actions actually taken against their Monte-Carlo return in
  the online data (the discounted sum of the trial's remaining rewards, truncated at the trial's end: a lower
  bound of the true return, since a successful object stays in place after it);
- how well Q and the advantage A(s, a) = Q(s, a) - Q(s, mu(s)) tell the frames of successful trials from
  those of failed ones (ROC AUC over frames: 0.5 is no information). AWAC's actor is a behaviour clone
  weighted by exp(A / beta), so an advantage AUC near 0.5 means the update cannot favour what succeeded;
- the AWAC weight mass that successful trials' frames get in batches of online frames, against their share
  of the frames (1.0: no preference), with the advantage the policy trains its actor on (``--policy.advantage``);
- how far the actor's mean action moved from the offline actor's on the online states.
- for both runs, the training trials that retry a direction after a failure in the same scene against first
  tries: how often each succeeds, and what share of the trials are retries (a loop stuck on a failing skill).

    python benchmarks/learning/update_diagnosis.py --run outputs/ft --cem_run outputs/ft_cem --out outputs/diagnosis
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

BATCH = 2048  # frames per forward pass
WEIGHT_BATCH = 256  # AWAC weights are a softmax over a training batch: batches of this many online frames
WEIGHT_DRAWS = 200


def run_trajectories(run: Path, obs_keys: list[str]) -> list[dict]:
    """The run's online trajectories (committed dataset, then pending files), read without touching the run."""
    import numpy as np

    from lerobot_ariel.online.recorder import load_pending, read_dataset_trajectories
    from lerobot_ariel.online.run_state import ONLINE_DATA, PENDING

    out = []
    root = run / ONLINE_DATA
    if (root / "meta" / "info.json").exists():
        for frames, z, backward, _, success in read_dataset_trajectories(root, "local/online", obs_keys):
            out.append({"frames": frames, "z": z, "backward": backward, "success": success})
    committed = len(out)
    for path in sorted((run / PENDING).glob("*.npz")):
        if int(path.stem) < committed:
            continue
        _, z, backward, _, frames = load_pending(path)
        frames["next.reward"] = np.asarray(frames["next.reward"]).reshape(-1)
        out.append({"frames": frames, "z": z, "backward": backward, "success": bool(frames["next.reward"].max() > 0)})
    return out


def frame_table(trajs: list[dict], obs_keys: list[str], gamma: float) -> dict:
    """Every online frame as arrays: observations, action, z, trial index, direction, trial success, MC return."""
    import numpy as np

    from lerobot_ariel.replay import returns_to_go

    cols = {k: [] for k in [*obs_keys, "action", "z", "trial", "backward", "success", "step", "mc_return", "reward"]}
    for i, t in enumerate(trajs):
        f = t["frames"]
        n = len(f["action"])
        for k in [*obs_keys, "action"]:
            cols[k].append(np.asarray(f[k]))
        cols["z"].append(np.repeat(np.asarray(t["z"], np.float32)[None], n, 0))
        cols["trial"].append(np.full(n, i))
        cols["backward"].append(np.full(n, t["backward"]))
        cols["success"].append(np.full(n, t["success"]))
        cols["step"].append(np.arange(n))
        has_next = np.r_[np.ones(n - 1, bool), False]
        cols["reward"].append(np.asarray(f["next.reward"], np.float32).reshape(-1))
        cols["mc_return"].append(returns_to_go(cols["reward"][-1], has_next, gamma, n))
    return {k: np.concatenate(v) for k, v in cols.items()}


def load_policy(path: Path):
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    policy = ARIELPolicy.from_pretrained(path).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(path))
    return policy, pre


def estimates(policy, pre, table: dict, obs_keys: list[str]) -> dict:
    """Q of the taken actions and V = Q at the actor's mean, reduced over the critics as the actor update does
    (``advantage_reduce``), and the actor's mean action, for every frame."""
    import numpy as np
    import torch

    from lerobot_ariel.dataset_schema import TASK_EMBEDDING
    from lerobot_ariel.online.buffer import to_policy_batch
    from lerobot_ariel.policies.ariel.awac_losses import reduce_critics

    columns = policy.config.next_observations == "columns"
    q, v, mean = [], [], []
    n = len(table["action"])
    for start in range(0, n, BATCH):
        sl = slice(start, min(n, start + BATCH))
        part = {k: table[k][sl] for k in obs_keys}
        part.update({f"next.{k}": table[k][sl] for k in obs_keys})  # s' unused: Q(s, a) needs s only
        part.update({"action": table["action"][sl].astype(np.float32), TASK_EMBEDDING: table["z"][sl],
                     "next.reward": np.zeros(sl.stop - sl.start, np.float32),
                     "next.done": np.zeros(sl.stop - sl.start, bool)})  # fmt: skip
        batch = pre(to_policy_batch([part], obs_keys, next_columns=columns))
        with torch.no_grad():
            est = policy.critic_estimates(batch)
        q.append(reduce_critics(est["q"], policy.config.advantage_reduce).numpy())
        v.append(reduce_critics(est["v"], policy.config.advantage_reduce).numpy())
        mean.append(est["mean"].numpy())
    return {"q": np.concatenate(q), "v": np.concatenate(v), "mean": np.concatenate(mean)}


def signal(est: dict, table: dict, sel, beta: float, clip: float | None, rng, offline_mean, seen: int = 0,
           gamma: float = 0.9666, kind: str = "q") -> dict:
    """The figures of one policy on the frames ``sel``; ``seen``: the trials the policy was trained on (the
    first-step AUC is measured on the later ones only, out of sample)."""
    import numpy as np
    from sklearn.metrics import roc_auc_score

    q, mc, adv = est["q"][sel], table["mc_return"][sel], (est["q"] - est["v"])[sel]
    # the one-step TD advantage r + gamma V(s') - V(s), with V at the actor's mean, within each trial (its
    # last frame has no s' and is left out), on the unrewarded frames only (a reward alone would tell success
    # apart): what the critic's sense of progress says of each action
    nxt = np.r_[table["trial"][1:] == table["trial"][:-1], False]
    v_next = np.r_[est["v"][1:], 0.0]
    td = table["reward"] + gamma * v_next - est["v"]
    td_sel = sel & nxt & (table["reward"] == 0)  # before the reward: progress, not the reward itself
    used = (np.where(nxt, td, est["q"] - est["v"]) if kind == "td" else est["q"] - est["v"])[sel]  # the actor's
    won = table["success"][sel].astype(bool)
    both = 0 < won.sum() < len(won)
    score = used if clip is None else np.minimum(used, clip)
    shares = []
    for _ in range(WEIGHT_DRAWS if both else 0):
        idx = rng.integers(0, len(used), min(WEIGHT_BATCH, len(used)))
        s = score[idx] / beta
        w = np.exp(s - s.max())
        w /= w.sum()
        frac = won[idx].mean()
        if 0 < frac < 1:
            shares.append(w[won[idx]].sum() / frac)
    # each later trial's first frame: can Q tell, before acting, which z will succeed on a trial it never saw?
    first = sel & (table["step"] == 0) & (table["trial"] >= seen)
    won0 = table["success"][first].astype(bool)
    drift = np.linalg.norm(est["mean"][sel] - offline_mean[sel], axis=1)
    return {
        "frames": int(sel.sum()),
        "q": float(q.mean()),
        "mc_return": float(mc.mean()),
        "bias": float((q - mc).mean()),
        "q_mc_corr": float(np.corrcoef(q, mc)[0, 1]) if q.std() > 0 and mc.std() > 0 else float("nan"),
        "q_success_auc": float(roc_auc_score(won, q)) if both else float("nan"),
        "start_q_success_auc": float(roc_auc_score(won0, est["q"][first])) if 0 < won0.sum() < len(won0)
        else float("nan"),
        "advantage_success_auc": float(roc_auc_score(won, adv)) if both else float("nan"),
        "td_advantage_success_auc": float(roc_auc_score(table["success"][td_sel].astype(bool), td[td_sel]))
        if 0 < table["success"][td_sel].sum() < td_sel.sum() else float("nan"),
        "advantage_success": float(adv[won].mean()) if won.any() else float("nan"),
        "advantage_failure": float(adv[~won].mean()) if (~won).any() else float("nan"),
        "weight_lift": float(np.mean(shares)) if shares else float("nan"),
        "actor_drift": float(drift.mean()),
    }


def policies_of(run: Path, saved: dict) -> list[tuple[str, Path]]:
    out = [("offline", Path(saved["policy"]["pretrained_path"]))]
    for ckpt in sorted((run / "checkpoints").glob("[0-9]*")):
        if (ckpt / "pretrained_model").is_dir() and not ckpt.name.endswith(".tmp"):
            out.append((f"trial {int(ckpt.name)}", ckpt / "pretrained_model"))
    return out


def evals_table(runs: dict[str, dict]) -> list[str]:
    """The runs' own evaluations side by side (same seed: the same evaluation layouts)."""
    trials = sorted({e["trial"] for st in runs.values() for e in st["evals"]})
    lines = ["| trial | " + " | ".join(f"{n} fwd | {n} bwd" for n in runs) + " |",
             "|---:|" + "---:|---:|" * len(runs)]  # fmt: skip
    for t in trials:
        cells = []
        for st in runs.values():
            e = next((e for e in st["evals"] if e["trial"] == t), {})
            cells += [f"{e['forward_success']:.2f}" if "forward_success" in e else "",
                      f"{e['backward_success']:.2f}" if "backward_success" in e else ""]  # fmt: skip
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    for name, st in runs.items():
        h = st["history"]
        warm = [r for r in h if r["trial"] >= (st.get("_warmup") or 0)]
        fw = [r for r in warm if r["direction"] == "forward"]
        lines.append(f"{name}: {st['updates']} updates; training success after the warm-up, forward "
                     f"{sum(r['success'] for r in fw)}/{len(fw)}; interventions {st['scheduled_resets']} scheduled + "
                     f"{st['unscheduled_resets']} unscheduled")  # fmt: skip
    return lines


def retries_table(runs: dict[str, dict]) -> list[str]:
    lines = ["", "Training trials after the warm-up: first tries (after a success or a person's reset) and retries "
             "(after a failure, same scene): trials, successes, success rate",
             "", "| run | direction | first tries | retries | these retries' share of all trials |",
             "|---|---|---|---|---:|"]  # fmt: skip
    from lerobot_ariel.practice import first_tries_and_retries

    for name, st in runs.items():
        total = sum(1 for r in st["history"] if r["trial"] >= (st.get("_warmup") or 0))
        for d, cell in first_tries_and_retries(st["history"], st.get("_warmup") or 0).items():
            f, r = cell["first"], cell["retry"]
            rate = [f"{c['successes'] / c['trials']:.2f}" if c["trials"] else "-" for c in (f, r)]
            lines.append(f"| {name} | {d} | {f['trials']}, {f['successes']}, {rate[0]} | {r['trials']}, "
                         f"{r['successes']}, {rate[1]} | {r['trials'] / max(total, 1):.2f} |")  # fmt: skip
    return lines


def plot(rows: list[dict], curves: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, (mc, q) in curves.items():
        a.plot(mc, q, marker="o", ms=3, label=name)
    hi = max(max(max(mc), max(q)) for mc, q in curves.values()) if curves else 1
    a.plot([0, hi], [0, hi], "k:", lw=1, label="Q = MC return")
    a.set(xlabel="Monte-Carlo return (binned)", ylabel="mean Q of the taken action",
          title="calibration on the online data, forward trials")  # fmt: skip
    a.legend(fontsize=7)
    names = [r["policy"] for r in rows]
    b.plot(names, [r["advantage_success_auc"] for r in rows], marker="o", label="advantage AUC")
    b.plot(names, [r["td_advantage_success_auc"] for r in rows], marker="v", label="TD advantage AUC")
    b.plot(names, [r["q_success_auc"] for r in rows], marker="s", label="Q AUC")
    b.plot(names, [r["start_q_success_auc"] for r in rows], marker="^",
           label="Q AUC, first step of trials after the checkpoint")
    b.axhline(0.5, color="k", ls=":", lw=1)
    b.set(ylim=(0.0, 1.0), ylabel="ROC AUC: successful vs failed trials' frames", title="what tells success apart")
    b.tick_params(axis="x", rotation=45, labelsize=7)
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "update_diagnosis.png", dpi=120)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="an ariel-finetune --output_dir with updates")
    ap.add_argument("--cem_run", type=Path, default=None, help="the same run with --updates_per_trajectory=0")
    ap.add_argument("--out", type=Path, default=None, help="where the plot and JSON go (default: --run)")
    ap.add_argument("--max_policies", type=int, default=6, help="checkpoints read: evenly spread, last included")
    ap.add_argument("--seed", type=int, default=0, help="the weight batches' draws")
    args = ap.parse_args()
    import datasets
    import numpy as np

    import lerobot_ariel  # noqa: F401

    datasets.disable_progress_bars()
    out = args.out or args.run
    out.mkdir(parents=True, exist_ok=True)
    saved = json.loads((args.run / "finetune_config.json").read_text())
    state = json.loads((args.run / "loop_state.json").read_text())
    state["_warmup"] = saved.get("warmup_trajectories", 0)
    runs = {"updates": state}
    if args.cem_run is not None:
        cem = json.loads((args.cem_run / "loop_state.json").read_text())
        cem["_warmup"] = state["_warmup"]
        runs = {"CEM alone": cem, "updates": state}
    print(f"# {saved['env']['task']}: {args.run}" + (f" beside {args.cem_run}" if args.cem_run else ""))
    print("\n".join(evals_table(runs)))
    print("\n".join(retries_table(runs)))

    policies = policies_of(args.run, saved)
    if len(policies) > args.max_policies:
        keep = np.unique(np.linspace(1, len(policies) - 1, args.max_policies - 1).round().astype(int))
        policies = [policies[0], *[policies[i] for i in keep]]
    offline, pre = load_policy(policies[0][1])
    obs_keys = [*offline.state_keys, *([offline.camera_key] if offline.camera_key else [])]
    cfg = offline.config
    table = frame_table(run_trajectories(args.run, obs_keys), obs_keys, cfg.discount)
    offline_est = estimates(offline, pre, table, obs_keys)
    rng = np.random.default_rng(args.seed)
    rows, curves = [], {}
    fwd = ~table["backward"]
    # calibration bins: the frames with no reward ahead, then deciles of the rest (most frames have none)
    positive = table["mc_return"][fwd][table["mc_return"][fwd] > 0]
    edges = np.unique(np.quantile(positive, np.linspace(0, 1, 11))) if len(positive) else np.zeros(1)
    which = np.where(table["mc_return"][fwd] > 0, 1 + np.clip(np.searchsorted(edges, table["mc_return"][fwd],
                                                                               side="right") - 1, 0, 9), 0)  # fmt: skip
    for name, path in policies:
        policy, pre = (offline, pre) if name == "offline" else load_policy(path)
        est = offline_est if name == "offline" else estimates(policy, pre, table, obs_keys)
        for direction, sel in (("forward", ~table["backward"]), ("backward", table["backward"])):
            if sel.sum() == 0:
                continue
            seen = 0 if name == "offline" else int(name.split()[-1])
            rows.append({"policy": name, "direction": direction,
                         **signal(est, table, sel, policy.config.beta, policy.config.clip_score, rng,
                                  offline_est["mean"], seen, policy.config.discount,
                                  policy.config.advantage)})  # fmt: skip
        mc_b = [float(table["mc_return"][fwd][which == b].mean()) for b in np.unique(which)]
        q_b = [float(est["q"][fwd][which == b].mean()) for b in np.unique(which)]
        curves[name] = (mc_b, q_b)

    won = table["success"]
    print(f"\nonline data: {int(table['trial'].max()) + 1} trials, {len(won)} frames, "
          f"{won[~table['backward']].mean():.2f} of forward frames in successful trials")  # fmt: skip
    print("\n| policy | direction | Q | MC return | Q - MC | corr(Q, MC) | Q AUC | Q AUC, first step | advantage AUC "
          "| TD advantage AUC | A success / fail | weight lift | actor drift |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['policy']} | {r['direction']} | {r['q']:.2f} | {r['mc_return']:.2f} | {r['bias']:+.2f} | "
              f"{r['q_mc_corr']:.2f} | {r['q_success_auc']:.2f} | {r['start_q_success_auc']:.2f} | "
              f"{r['advantage_success_auc']:.2f} | {r['td_advantage_success_auc']:.2f} | "
              f"{r['advantage_success']:+.3f} / {r['advantage_failure']:+.3f} | {r['weight_lift']:.2f} | "
              f"{r['actor_drift']:.3f} |")  # fmt: skip
    plot([r for r in rows if r["direction"] == "forward"], curves, out)
    (out / "update_diagnosis.json").write_text(json.dumps({"run": str(args.run), "rows": rows,
                                                            "evals": {k: v["evals"] for k, v in runs.items()}},
                                                           indent=2))  # fmt: skip
    print(f"\nplot: {out / 'update_diagnosis.png'}; figures: {out / 'update_diagnosis.json'}")


if __name__ == "__main__":
    main()
