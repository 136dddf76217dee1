"""An experiment's markdown table and plots from its runs' own files (loop_state.json, summary.json, the
generalization results): mean and standard error over seeds, interventions in full (scheduled + the ones
the scene needed), and why the unscheduled ones happened."""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from .engines import done_info, is_done
from .plan import ExperimentSpec, Job


def mean_se(values: list[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")


def fmt(values: list[float], digits: int = 2) -> str:
    m, se = mean_se(values)
    if not np.isfinite(m):
        return "-"
    return f"{m:.{digits}f}" if not np.isfinite(se) else f"{m:.{digits}f} ± {se:.{digits}f}"


def binomial_se(rates: list[float], episodes: int | None) -> float:
    """The standard error of the mean of per-seed success rates from their episodes alone (each a binomial
    estimate from ``episodes`` episodes): what the evaluation's own noise contributes, beside the spread over seeds."""
    v = np.asarray([x for x in rates if x is not None and np.isfinite(x)], float)
    if not len(v) or not episodes:
        return float("nan")
    return float(np.sqrt(np.sum(v * (1 - v) / episodes)) / len(v))


def fmt_b(values: list[float], episodes: int | None, digits: int = 2) -> str:
    """``fmt`` with the binomial standard error beside the one over seeds."""
    b, text = binomial_se(values, episodes), fmt(values, digits)
    return text + (f" (± {b:.{digits}f})" if np.isfinite(b) and text != "-" else "")


def load_run(root: Path, job: Job) -> dict | None:
    run = Path(job.info["run"])
    try:
        state = json.loads((run / "loop_state.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    summary = {}
    if (run / "summary.json").exists():
        summary = json.loads((run / "summary.json").read_text())
    try:
        config = json.loads((run / "finetune_config.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        config = {}
    history = state.get("history", [])
    return {
        "episodes": config.get("eval_episodes"),
        "warmup": config.get("warmup_trajectories"),
        "evals": [e for e in state.get("evals", []) if "forward_success" in e],
        "history": history,
        "summary": summary,
        "done": is_done(root, job),
        "wall_s": done_info(root, job).get("wall_s"),
        "trials": state.get("trial", 0),
        "scheduled": state.get("scheduled_resets", 0),
        "unscheduled": state.get("unscheduled_resets", 0),
    }


RESUMED = ("set up again when a stopped run resumed", None)


def unscheduled_causes(history: list[dict], unscheduled: int | None = None) -> Counter:
    """Unscheduled resets by (what the scene showed, the direction of the trial that left it so).

    ``unscheduled`` is the run's counter. It also counts the scene a person sets up again when a stopped run
    resumes, which no trial's row records, so the difference is counted as ``RESUMED``."""
    out = Counter()
    for prev, row in zip(history, history[1:], strict=False):
        if row.get("external_reset") == "unscheduled":
            cause = row.get("reset_cause") or "unknown (a replayed trial)"
            # "the duck fell off the table" -> "fell off the table" (registry names hold no spaces)
            what = cause.split(" ", 2)[2] if cause.startswith("the ") and cause.count(" ") >= 2 else cause
            out[(what, prev["direction"])] += 1
    if unscheduled is not None and unscheduled > sum(out.values()):
        out[RESUMED] = unscheduled - sum(out.values())
    return out


def _runs_by(jobs: list[Job], root: Path) -> dict:
    runs = defaultdict(dict)  # (method, target) -> seed -> run
    for job in jobs:
        if job.stage != "finetune":
            continue
        r = load_run(root, job)
        if r is not None:
            runs[job.info["method"], job.info["target"]][job.info["seed"]] = r
    return runs


def _prior_skills_by(jobs: list[Job], root: Path) -> dict:
    """(target) -> seed -> prior_skills.json (the best prior task vector per direction), finished jobs only."""
    out = defaultdict(dict)
    for job in jobs:
        if job.stage == "prior_skills" and is_done(root, job):
            try:
                out[job.info["target"]][job.info["seed"]] = json.loads(Path(job.info["result"]).read_text())
            except (FileNotFoundError, json.JSONDecodeError):
                continue
    return out


def write_report(exp: ExperimentSpec, jobs: list[Job], root: Path, scale: str) -> Path:
    out = root / "reports"
    out.mkdir(parents=True, exist_ok=True)
    runs = _runs_by(jobs, root)
    lines = [
        f"# {exp.title} (`{exp.name}`, scale `{scale}`)",
        "",
        f"Paper: {exp.claim}",
        "",
        f"Targets: {', '.join(exp.targets)}; seeds {exp.seeds}; sweep folder `{root}`.",
        "",
    ]
    if exp.kind == "generalization":
        lines += _generalization_table(exp, jobs)
    else:
        skills = _prior_skills_by(jobs, root)
        lines += _online_table(exp, runs, skills)
        lines += _differences(exp, runs, skills)
        lines += _ingredients(exp, runs)
        lines += _trials_table(exp, runs)
        lines += _causes(exp, runs)
    plots = plot_experiment(exp, runs, out)
    lines += ["", *[f"![{p.stem}]({p.name})" for p in plots]]
    path = out / f"{exp.name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _final(run: dict, key: str):
    return run["evals"][-1].get(key) if run["evals"] else None


def _at_warmup(run: dict, key: str):
    """Success at the evaluation at the end of the warm-up (the offline networks and CEM's z, no update yet)."""
    w = run.get("warmup")
    hits = [e.get(key) for e in run["evals"] if w and e.get("trial") == w]
    return hits[0] if hits else None


def _last_trial(run: dict):
    return run["evals"][-1].get("trial") if run["evals"] else None


def _span(values: list) -> str:
    v = sorted({x for x in values if x is not None})
    return "-" if not v else str(v[0]) if len(v) == 1 else f"{v[0]}-{v[-1]}"


def _online_table(exp: ExperimentSpec, runs: dict, skills: dict) -> list[str]:
    key = "backward_success" if exp.kind == "backward" else "forward_success"
    what = "backward (reset)" if exp.kind == "backward" else "forward (target)"
    lines = [
        f"| method | target | seeds done | {what} at trial 0 | at the warm-up's end (no update yet) | at the end | "
        "max over evaluations | other direction at the end | interventions: scheduled + unscheduled | "
        "unscheduled per 100 trials | trials | wall per run (min) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    other = "forward_success" if key == "backward_success" else "backward_success"
    direction = "backward" if exp.kind == "backward" else "forward"
    episodes = set()
    for m in exp.methods.values():
        for t in exp.targets:
            seeds = runs.get((m.name, t), {})
            rs = [r for r in seeds.values() if r["done"]]  # figures from finished runs only
            partial = len(seeds) - len(rs)
            done = f"{len(rs)}/{len(exp.seeds)}" + (f" (+{partial} unfinished)" if partial else "")
            if not rs:
                lines.append(f"| {m.label} | {t} | {done} | | | | | | | | | |")
                continue
            n = rs[0]["episodes"]
            episodes.update(r["episodes"] for r in rs)
            first = [r["evals"][0].get(key) if r["evals"] else None for r in rs]
            warm = [_at_warmup(r, key) for r in rs]
            warms = sorted({r["warmup"] for r in rs if _at_warmup(r, key) is not None})
            best = [max(e.get(key, 0.0) for e in r["evals"]) if r["evals"] else None for r in rs]
            walls = [r["wall_s"] / 60 for r in rs if r["wall_s"]]
            per100 = [100 * r["unscheduled"] / r["trials"] for r in rs if r["trials"]]
            lines.append(
                f"| {m.label} | {t} | {done} | {fmt_b(first, n)} | "
                f"{fmt_b(warm, n) + (f' (trial {warms[0]})' if len(warms) == 1 else '')} | "
                f"**{fmt_b([_final(r, key) for r in rs], n)}** (trial {_span([_last_trial(r) for r in rs])}) | "
                f"{fmt(best)} | {fmt_b([_final(r, other) for r in rs], n)} | {fmt([r['scheduled'] for r in rs], 1)} + "
                f"{fmt([r['unscheduled'] for r in rs], 1)} | {fmt(per100, 1)} | {fmt([r['trials'] for r in rs], 0)} | "
                f"{fmt(walls, 1)} |"
            )
    if exp.best_prior_skill:
        for t in exp.targets:
            got = skills.get(t, {})
            done = f"{len(got)}/{len(exp.seeds)}"
            mine = [g["best"].get(direction, {}).get("success") for g in got.values()]
            theirs = [g["best"].get("forward" if direction == "backward" else "backward", {}).get("success")
                      for g in got.values()]  # fmt: skip
            n = next(iter(got.values()))["episodes"] if got else None
            cell = f"**{fmt_b(mine, n)}**" if got else ""
            lines.append(
                f"| best prior skill in hindsight | {t} | {done} | | | {cell} | | {fmt_b(theirs, n) if got else ''} "
                "| | | | |"
            )
    lines += [
        "",
        "Mean ± standard error over the seeds, and in brackets ± the binomial standard error of that mean "
        f"(the evaluation episodes' own noise: {', '.join(map(str, sorted(e for e in episodes if e))) or '?'} "
        "episodes per direction and evaluation, each from a fresh layout; the layouts differ per seed). "
        '"At the end" is the last evaluation; "max over evaluations" is each run\'s highest evaluation, an '
        "optimistic figure.",
    ]
    if exp.best_prior_skill:
        lines += [
            "",
            "Best prior skill in hindsight: the offline prior policy with each prior task vector of that direction "
            "held fixed (mean action, no update, no search) on the same seed's evaluation layouts, the best vector "
            "per seed (`python -m lerobot_ariel.experiments.prior_skills`). Being the maximum of several estimates, "
            "it is biased upward by about one binomial standard error.",
        ]
    return lines


def _differences(exp: ExperimentSpec, runs: dict, skills: dict) -> list[str]:
    """Each method's success at the end minus its baseline's (a method's ``baseline``, else the experiment's
    cem_alone: same seed, same layouts) and minus the best prior skill's: what the updates add. Paired by seed;
    ± over seeds, with the binomial standard error in brackets."""
    key = "backward_success" if exp.kind == "backward" else "forward_success"
    direction = "backward" if exp.kind == "backward" else "forward"

    def baseline(m):
        name = m.baseline or "cem_alone"
        return name if name in exp.methods and name != m.name else None

    references = {"cem_alone", *(baseline(m) for m in exp.methods.values())}
    others = [m for m in exp.methods.values() if m.name not in references]
    refs = {}
    if any(baseline(m) for m in others):
        refs["its CEM alone"] = lambda m, t, s: _final_of(runs, baseline(m), t, s, key) if baseline(m) else None
    if exp.best_prior_skill:
        refs["the best prior skill"] = lambda m, t, s: (
            skills.get(t, {}).get(s, {}).get("best", {}).get(direction, {}).get("success")
        )
    if not refs or not others:
        return []
    lines = [
        "",
        f"What each method adds at the end ({direction}), paired by seed: its success minus the reference's (its CEM "
        "alone: the method's `baseline`, else CEM alone; the same seeds, hence the same evaluation layouts):",
        "",
        "| method | its CEM alone | "
        + " | ".join(f"{t}: − {ref}" for ref in refs for t in [*exp.targets, "all"])
        + " |",
        "|---|---|" + "---:|" * (len(refs) * (len(exp.targets) + 1)),
    ]
    for m in others:
        cells = [_paired(exp, runs, m.name, lambda t, s, m=m, ref=ref: ref(m, t, s), key, t)
                 for ref in refs.values() for t in [*exp.targets, "all"]]  # fmt: skip
        base = exp.methods[baseline(m)].label if baseline(m) else "-"
        lines.append(f"| {m.label} | {base} | " + " | ".join(cells) + " |")
    return lines


def _paired(exp: ExperimentSpec, runs: dict, method: str, reference, key: str, target: str) -> str:
    """``method``'s success at the end minus ``reference(target, seed)``, paired by seed, on one target or "all":
    the mean ± its standard error over the pairs, the binomial standard error in brackets, the pair count."""
    diffs, var = [], []
    for t in exp.targets if target == "all" else [target]:
        for seed, r in runs.get((method, t), {}).items():
            mine, theirs = _final(r, key) if r["done"] else None, reference(t, seed)
            if mine is None or theirs is None:
                continue
            n = r["episodes"]
            diffs.append(mine - theirs)
            var.append((mine * (1 - mine) + theirs * (1 - theirs)) / n if n else np.nan)
    if not diffs:
        return "-"
    return f"{fmt(diffs)} (± {float(np.sqrt(np.nansum(var)) / len(diffs)):.2f}), n={len(diffs)}"


def _ingredients(exp: ExperimentSpec, runs: dict) -> list[str]:
    """What each listed setting adds at the end: the run with it minus the run without it, paired by seed."""
    items = [i for i in exp.ingredients if i["with"] in exp.methods and i["without"] in exp.methods]  # --methods
    if not items:
        return []
    key = "backward_success" if exp.kind == "backward" else "forward_success"
    lines = [
        "",
        "What each setting adds at the end, paired by seed: the method with it minus the method without it (they "
        "differ in that setting only):",
        "",
        "| setting | with | without | " + " | ".join([*exp.targets, "all"]) + " |",
        "|---|---|---|" + "---:|" * (len(exp.targets) + 1),
    ]
    for item in items:
        without = item["without"]
        cells = [_paired(exp, runs, item["with"], lambda t, s, w=without: _final_of(runs, w, t, s, key), key, t)
                 for t in [*exp.targets, "all"]]  # fmt: skip
        lines.append(f"| {item['adds']} | {exp.methods[item['with']].label} | {exp.methods[without].label} | "
                     + " | ".join(cells) + " |")  # fmt: skip
    return lines


def trial_shares(history: list[dict]) -> dict[str, float]:
    """Where one run's training trials went: trials per direction, the success of its first tries and of its
    retries (``practice.first_tries_and_retries``), and the share of all trials that were retries. A loop whose
    trials are mostly failing retries learns from little else, and the evaluation's fresh layouts do not show it
    (RESULTS.md, "Issue 24, twelfth session")."""
    from ..practice import first_tries_and_retries  # the loop's own definition, which --explore_after_failures uses

    out: dict[str, float] = {}
    retries = 0
    for d, cell in first_tries_and_retries(history).items():
        out[f"{d}_trials"] = float(cell["first"]["trials"] + cell["retry"]["trials"])
        for kind in ("first", "retry"):
            n = cell[kind]["trials"]
            out[f"{d}_{kind}_success"] = cell[kind]["successes"] / n if n else np.nan
        retries += cell["retry"]["trials"]
    out["retry_share"] = retries / len(history) if history else np.nan
    return out


def _trials_table(exp: ExperimentSpec, runs: dict) -> list[str]:
    keys = [f"{d}_{k}" for d in ("forward", "backward") for k in ("trials", "first_success", "retry_success")]
    rows = []
    for m in exp.methods.values():
        for t in exp.targets:
            shares = [trial_shares(r["history"]) for r in runs.get((m.name, t), {}).values()
                      if r["done"] and r["history"]]  # fmt: skip
            if shares:
                cells = [fmt([s[k] for s in shares if np.isfinite(s[k])], 0 if k.endswith("trials") else 2)
                         for k in [*keys, "retry_share"]]  # fmt: skip
                rows.append(f"| {m.label} | {t} | {len(shares)} | " + " | ".join(cells) + " |")
    if not rows:
        return []
    return [
        "",
        "Where the training trials went (finished runs, every trial, the warm-up's included; mean ± standard error "
        "over seeds): trials per direction, "
        "split by what they start from. A first try follows a success or a person's reset, as the evaluation's "
        "fresh layouts do; a retry follows a failure of its direction in the same scene "
        "(`lerobot_ariel.practice.is_retry`; with the mean action it repeats the motion that failed).",
        "",
        "| method | target | runs | forward trials | forward first tries' success | forward retries' success | "
        "backward trials | backward first tries' success | backward retries' success | retries' share of all "
        "trials |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        *rows,
    ]


def _final_of(runs: dict, method: str, target: str, seed: int, key: str):
    r = runs.get((method, target), {}).get(seed)
    return _final(r, key) if r and r["done"] else None


def _causes(exp: ExperimentSpec, runs: dict) -> list[str]:
    rows = []
    for m in exp.methods.values():
        total = Counter()
        for t in exp.targets:
            for r in runs.get((m.name, t), {}).values():
                total += unscheduled_causes(r["history"], r["unscheduled"])
        if total:
            parts = "; ".join(f"{n} x the object {what} after a {d} trial" if d else f"{n} x the scene {what}"
                              for (what, d), n in total.most_common())  # fmt: skip
            rows.append(f"- {m.label}: {parts}")
    if not rows:
        return []
    return ["", "Why the scene needed a person (unscheduled resets, all targets and seeds):", "", *rows]


def _generalization_table(exp: ExperimentSpec, jobs: list[Job]) -> list[str]:
    results = defaultdict(lambda: defaultdict(list))  # method -> trial -> [mean over tasks, per seed and target]
    tasks = set()
    for job in jobs:
        if job.stage != "generalization":
            continue
        path = Path(job.info["result"]) / "generalization.json"
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        tasks.update(data["tasks"])
        for row in data["rows"]:
            results[job.info["method"]][row["trial"]].append(row["mean"])
    trials = sorted({t for r in results.values() for t in r})
    lines = ["| method | " + " | ".join(f"after {t} trials" for t in trials) + " |", "|---|" + "---:|" * len(trials)]
    for m in exp.methods.values():
        lines.append(f"| {m.label} | " + " | ".join(fmt(results[m.name].get(t, [])) for t in trials) + " |")
    lines += [
        "",
        f"Forward success on the target's container with unseen objects ({', '.join(sorted(tasks))}), "
        "mean over those tasks, then mean ± standard error over targets and seeds.",
    ]
    return lines


def plot_series(exp: ExperimentSpec, runs: dict) -> tuple[dict, dict, dict]:
    """What the plots draw: per (method, target) the runs behind its curve (the table's finished runs; a
    target's unfinished ones only while none has finished there), one colour per method and one legend label per
    method with its run count per target. A method keeps its colour on a target where another has no runs."""
    curves = {}
    for m in exp.methods.values():
        for t in exp.targets:
            rs = [r for r in runs.get((m.name, t), {}).values() if r["evals"]]
            curves[m.name, t] = [r for r in rs if r.get("done")] or rs
    colours = {m.name: f"C{i % 10}" for i, m in enumerate(exp.methods.values())}
    labels = {m.name: f"{m.label} (n = {' / '.join(str(len(curves[m.name, t])) for t in exp.targets)})"
              for m in exp.methods.values()}  # fmt: skip
    return curves, colours, labels


def plot_experiment(exp: ExperimentSpec, runs: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if exp.kind == "generalization" or not runs:
        return []
    key = "backward_success" if exp.kind == "backward" else "forward_success"
    curves, colours, labels = plot_series(exp, runs)
    paths = []
    for x_key, xlabel in (("trial", "online trials"), ("interventions", "external resets (scheduled + unscheduled)")):
        height = 3.6 + 0.25 * len(exp.methods)
        fig, axes = plt.subplots(1, len(exp.targets), figsize=(5 * len(exp.targets), height), squeeze=False)
        for ax, t in zip(axes[0], exp.targets, strict=True):
            for m in exp.methods.values():
                rs = curves[m.name, t]
                if not rs:
                    continue
                n = min(len(r["evals"]) for r in rs)
                xs = np.array([[r["evals"][i].get(x_key, 0) for i in range(n)] for r in rs], float)
                ys = np.array([[r["evals"][i].get(key, np.nan) for i in range(n)] for r in rs], float)
                x, y = xs.mean(0), ys.mean(0)
                se = ys.std(0, ddof=1) / np.sqrt(len(rs)) if len(rs) > 1 else np.zeros_like(y)
                ax.plot(x, y, "o-", color=colours[m.name], label=labels[m.name])
                ax.fill_between(x, y - se, y + se, color=colours[m.name], alpha=0.2)
            ax.set(title=t, xlabel=xlabel, ylabel=key.replace("_", " "), ylim=(-0.05, 1.05))
            ax.grid(alpha=0.3)
            if not ax.get_legend_handles_labels()[0]:  # the sweep has not evaluated this target yet
                ax.text(0.5, 0.5, "no evaluation yet", ha="center", va="center", transform=ax.transAxes)
        # one legend for all targets, below them: long method labels would cover the curves inside an axis
        handles = {lab: h for ax in axes[0] for h, lab in zip(*ax.get_legend_handles_labels(), strict=True)}
        rows = -(-len(handles) // 2) if handles else 0
        if handles:
            fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=2, fontsize=8, frameon=False)
        fig.suptitle(exp.title)
        fig.tight_layout(rect=(0, 0.06 * rows, 1, 1))
        path = out / f"{exp.name}_{'trials' if x_key == 'trial' else 'interventions'}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
