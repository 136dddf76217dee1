"""Push an ARIEL dataset to the Hugging Face Hub with LeRobot's ``push_to_hub`` and a dataset card
that lists its tasks and their directions."""

from __future__ import annotations

import json
from pathlib import Path

from lerobot_ariel.dataset_txn import atomic_write_text
from lerobot_ariel.task_table import TASK_TABLE_FILE, read_task_table, stored_task_table

from .inspect import DatasetError, load, summary_table, validate

CITATION = """@inproceedings{walke2022ariel,
  title     = {Don't Start From Scratch: Leveraging Prior Data to Automate Robotic Reinforcement Learning},
  author    = {Walke, Homer and Yang, Jonathan and Yu, Albert and Kumar, Aviral and Orbik, J{\\k{e}}drzej
               and Singh, Avi and Levine, Sergey},
  booktitle = {Conference on Robot Learning (CoRL)},
  year      = {2022}
}"""


def card_description(ds) -> str:
    """The card's description: what the data is, and the task table with directions and counts."""
    summaries = validate(ds)
    table = read_task_table(ds.root, list(ds.meta.tasks.index))
    lines = [
        "Multi-task robot data for ARIEL (autonomous RL from prior data), made with "
        "[lerobot-ariel](https://pypi.org/project/lerobot_policy_ariel/). Every task string below is a "
        "forward task (do it) or a backward task (undo it, i.e. reset); `meta/ariel_tasks.json` holds the same "
        "table. Rewards are sparse 0/1 (`next.reward`); `next.done` marks the end of each trajectory.",
        "",
        "## Tasks",
        "",
        summary_table(summaries),
        "",
        "| task | object | container | reverse task |",
        "|---|---|---|---|",
    ]
    for task in sorted(table):
        row = table[task]
        lines.append(
            f"| {task} | {row.get('object') or ''} | {row.get('container') or ''} | {row.get('reverse') or ''} |"
        )
    return "\n".join(lines)


def push(root: Path, repo_id: str, private: bool = False, license: str = "apache-2.0", branch: str | None = None):
    if repo_id.count("/") != 1 or repo_id.startswith("local/"):
        raise DatasetError(f"--dataset.repo_id {repo_id!r} must be a Hub id 'user_or_org/name'")
    ds = load(root, repo_id)
    description = card_description(ds)  # validates first: nothing unusable is pushed
    # push_to_hub uploads the folder as it is (all but images/): a table that LeRobot's edit tools dropped
    # goes up rebuilt from the registry, so a pull (which fetches meta/) brings it back
    table = read_task_table(ds.root, list(ds.meta.tasks.index))
    if stored_task_table(ds.root) != table:
        # atomic: killed mid-write, the dataset keeps the table it had (a user's own rows included)
        atomic_write_text(Path(ds.root) / TASK_TABLE_FILE, json.dumps(table, indent=2, sort_keys=True))
    try:
        ds.push_to_hub(
            branch=branch,
            tags=["ariel", "widowx", "reinforcement-learning", "offline-rl"],
            license=license,
            private=private,
            dataset_description=description,
            paper="Walke et al., Don't Start From Scratch: Leveraging Prior Data to Automate Robotic Reinforcement "
            "Learning, CoRL 2022",
            url="https://sites.google.com/view/ariel-berkeley/",
            citation_bibtex=CITATION,
        )
    except Exception as e:
        raise DatasetError(
            f"push to {repo_id} failed: {type(e).__name__}: {e} (log in with `hf auth login`; unset HF_HUB_OFFLINE)"
        ) from e
