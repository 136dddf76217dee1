"""What an ariel-finetune run's updates added: its before/after beside CEM alone and the best prior skill.

An online run improves by CEM choosing among the prior skills (task vectors) and by its gradient updates.
This puts its evaluation beside the same run with ``--updates_per_trajectory=0`` (CEM alone, the same seed
and so the same evaluation layouts) and beside the best prior task vector held fixed, chosen in hindsight
(``benchmarks/learning/prior_skills_on_target.py --json``): what the updates add is the difference to CEM alone,
and the online phase beats direct transfer only above the best prior skill. The rows also go into the run's
``summary.json`` under ``comparison``.

    python benchmarks/learning/compare_runs.py --run outputs/ft --cem_run outputs/ft_cem --prior_skills outputs/skills.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def rate(p: float | None, n: int) -> str:
    """A success rate with its binomial standard error over ``n`` episodes."""
    if p is None or not n:
        return "-"
    return f"{p:.2f} ± {(p * (1 - p) / n) ** 0.5:.2f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="an ariel-finetune --output_dir (with updates)")
    ap.add_argument("--cem_run", type=Path, required=True, help="the same run with --updates_per_trajectory=0")
    ap.add_argument("--prior_skills", type=Path, default=None, help="prior_skills_on_target.py --json output")
    args = ap.parse_args()
    for run in (args.run, args.cem_run):
        if not (run / "summary.json").exists():
            raise SystemExit(f"compare_runs: {run} has no summary.json: let its ariel-finetune run finish first")
    summary = json.loads((args.run / "summary.json").read_text())
    cem = json.loads((args.cem_run / "summary.json").read_text())
    n = int(json.loads((args.run / "finetune_config.json").read_text()).get("eval_episodes", 0))
    rows = [
        ("before (the offline policy, the prior mixtures)", summary["eval_before"]),
        (f"after {summary['trials']} trials, CEM alone (no updates)", cem["eval_after"]),
        (f"after {summary['trials']} trials, CEM + {summary['updates']} updates", summary["eval_after"]),
    ]
    comparison = {"cem_alone": cem["eval_after"], "cem_alone_interventions": cem["interventions"]}
    skills = None
    if args.prior_skills is not None:
        skills = json.loads(args.prior_skills.read_text())
        best = skills.get("best", {})
        rows.append((f"best prior skill held fixed ({best.get('forward', {}).get('vector', '-')}, forward; "
                     f"{best.get('backward', {}).get('vector', '-')}, backward)",
                     {f"{d}_success": b["success"] for d, b in best.items()}))  # fmt: skip
        comparison["best_prior_skill"] = best
    after, alone = summary["eval_after"].get("forward_success"), cem["eval_after"].get("forward_success")
    if after is not None and alone is not None:
        comparison["updates_add_forward"] = after - alone
    print(f"\n| {n} episodes per direction, ± binomial standard error | forward (target) | backward (reset) |")
    print("|---|---:|---:|")
    for name, r in rows:
        episodes = skills["episodes"] if (skills and name.startswith("best")) else n
        print(f"| {name} | {rate(r.get('forward_success'), episodes)} | {rate(r.get('backward_success'), episodes)} |")
    if "updates_add_forward" in comparison:
        print(f"\nwhat the updates added (forward, after minus CEM alone): {comparison['updates_add_forward']:+.2f}; "
              f"interventions {summary['interventions']} with updates, {cem['interventions']} CEM alone")  # fmt: skip
    from lerobot_ariel.dataset_txn import atomic_write_text

    summary["comparison"] = comparison
    atomic_write_text(args.run / "summary.json", json.dumps(summary, indent=2))  # the run's own file: never torn


if __name__ == "__main__":
    main()
