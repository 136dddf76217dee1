"""PNG plots of a fine-tuning run: deployed success vs trials, and interventions vs trials."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_run(state, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    out = Path(out)
    paths = []
    evals = [e for e in state.evals if "forward_success" in e]
    if evals:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        trials = [e["trial"] for e in evals]
        ax.plot(trials, [e["forward_success"] for e in evals], "o-", label="forward (target task)")
        ax.plot(trials, [e["backward_success"] for e in evals], "s--", label="backward (reset task)")
        ax.set(xlabel="training trials", ylabel="episodic success", ylim=(-0.05, 1.05),
               title="ARIEL online fine-tuning: deployed policy")  # fmt: skip
        paths.append(_save(plt, fig, ax, out / "success.png"))
    if state.history:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        trials = np.array([h["trial"] + 1 for h in state.history])
        ax.step(trials, [h["interventions"] for h in state.history], where="post", label="external resets")
        fwd = np.cumsum([h["success"] and h["direction"] == "forward" for h in state.history])
        ax.plot(trials, fwd, label="forward successes (training)")
        ax.set(xlabel="training trials", ylabel="count", title="Interventions vs. autonomous successes")
        paths.append(_save(plt, fig, ax, out / "interventions.png"))
    return paths


def _save(plt, fig, ax, path: Path) -> Path:
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
