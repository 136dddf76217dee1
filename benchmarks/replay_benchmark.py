"""In-memory transition store: bytes per transition and load rate from a LeRobotDataset.

python benchmarks/replay_benchmark.py --root <dataset made by ariel-collect>
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

from lerobot_ariel.replay import load_transition_store


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, required=True)
    args = ap.parse_args()
    repo_id = json.loads((args.root / "meta" / "ariel_collection.json").read_text())["config"]["repo_id"]
    t = time.perf_counter()
    store = load_transition_store(args.root, repo_id)
    dt = time.perf_counter() - t
    n = len(store)
    per = store.nbytes / n
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    for _ in range(200):
        store.sample_meta_batch(8, 64, rng)
    sample_ms = (time.perf_counter() - t) / 200 * 1e3
    peak_gib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"{n} frames loaded in {dt:.1f} s = {n / dt:.0f} frames/s (opening the dataset included)")
    print(f"{per:.0f} bytes per transition -> 1M transitions: {per * 1e6 / 1e9:.2f} GB ({per * 1e6 / 2**30:.2f} GiB)")
    print(f"meta batch 8 x 64 (s, a, r, s'): {sample_ms:.2f} ms; peak RSS {peak_gib:.2f} GiB")


if __name__ == "__main__":
    main()
