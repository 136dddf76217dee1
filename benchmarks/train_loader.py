"""Is ``lerobot-train`` on 48x48 image data bound by the update or by the loading of s'?

    python benchmarks/train_loader.py [--data ROOT] [--steps 60 --batch_size 256 --num_workers 0]

On image data with ``observation.next_*`` columns (``ariel-collect --with_images=true --next_observations=true``,
collected here into a scratch folder unless ``--data`` is given), it runs the stock ``lerobot-train
--policy.type=ariel`` once per way of reading s': LeRobot's delta indices (``--policy.next_observations=delta``,
each frame decodes its successor too) and the stored columns (``columns``). From lerobot-train's own log
(``updt_s``, ``data_s`` per logged interval, the first interval dropped as warm-up) it prints the samples/s
of the whole step and of the update alone, and beside them the update-only rate of the same CNN at the same
batch from ``benchmarks/train_throughput.py`` in the same run: the loader keeps up when the whole step
reaches 80 % of that.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
HERE = Path(__file__).resolve().parent
LOG = re.compile(r"step:(\S+) .*updt_s:([0-9.]+) data_s:([0-9.]+)")


STARTER = None  # with --warm_start: the warm server (lerobot_ariel/experiments/warm_start.py) commands fork from


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    return STARTER.run(cmd) if STARTER is not None else subprocess.run(cmd, capture_output=True, text=True)


def collect(root: Path, trajectories: int) -> None:
    res = _run([str(BIN / "ariel-collect"), f"--dataset.root={root}", "--dataset.repo_id=local/loader_bench",
                f"--trajectories_per_task={trajectories}", "--with_images=true", "--next_observations=true",
                "--workers=2"])  # fmt: skip
    if res.returncode != 0:
        raise SystemExit(f"train_loader: ariel-collect failed:\n{(res.stdout + res.stderr)[-3000:]}")


def train(data: Path, out: Path, mode: str, args) -> dict:
    cmd = [str(BIN / "lerobot-train"), "--policy.type=ariel", "--policy.encoder=cnn", f"--dataset.root={data}",
           "--dataset.repo_id=local/loader_bench", f"--output_dir={out}", f"--steps={args.steps}",
           f"--batch_size={args.batch_size}", f"--num_workers={args.num_workers}", f"--log_freq={args.log_freq}",
           "--save_checkpoint=false", f"--policy.next_observations={mode}", "--policy.push_to_hub=false",
           "--wandb.enable=false", "--policy.device=cpu"]  # fmt: skip
    start = time.monotonic()
    res = _run(cmd)
    wall = time.monotonic() - start
    if res.returncode != 0:
        raise SystemExit(f"train_loader: lerobot-train ({mode}) failed:\n{(res.stdout + res.stderr)[-3000:]}")
    rows = [(float(u), float(d)) for _, u, d in LOG.findall(res.stdout + res.stderr)][1:]  # the first: warm-up
    if not rows:
        raise SystemExit("train_loader: no logged interval after the first; raise --steps above 2 x --log_freq")
    update = statistics.median(u for u, _ in rows)
    data_s = statistics.median(d for _, d in rows)
    return {
        "mode": mode,
        "update_s": update,
        "data_s": data_s,
        "intervals": len(rows),
        "wall_s": round(wall, 1),
        "samples_per_s": args.batch_size / (update + data_s),
        "update_only_per_s": args.batch_size / update,
    }


def update_only_rate(args) -> float:
    """train_throughput.py's CNN samples/s at this batch (its timing loop on ready tensors: no loading)."""
    import torch

    sys.path.insert(0, str(HERE))
    from train_throughput import time_ariel

    torch.set_num_threads(args.threads)
    return statistics.median(time_ariel("cnn", args.batch_size, 48, 5, 1)["samples_per_s"] for _ in range(2))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=None, help="image data with next columns (default: collect some)")
    ap.add_argument("--trajectories", type=int, default=4, help="per training task, when collecting")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--log_freq", type=int, default=10)
    ap.add_argument("--batch_size", type=int, default=256)
    ap.add_argument("--num_workers", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--modes", default="delta,columns")
    ap.add_argument("--warm_start", action="store_true",
                    help="fork ariel-collect and lerobot-train from one process that has imported them (the figures "
                         "come from lerobot-train's log, without its imports either way)")  # fmt: skip
    args = ap.parse_args(argv)
    global STARTER
    with tempfile.TemporaryDirectory(prefix="ariel-loader-") as tmp:
        if args.warm_start:
            from lerobot_ariel.experiments.warm_start import WarmStarter

            modules = ["lerobot_ariel", "lerobot_ariel.scripts.ariel_collect", "lerobot.scripts.lerobot_train"]
            STARTER = WarmStarter(modules, dict(os.environ), Path(tmp) / "warm_start.log")
        try:
            data = args.data
            if data is None:
                data = Path(tmp) / "data"
                collect(data, args.trajectories)
            results = [train(data, Path(tmp) / f"train_{m}", m, args) for m in args.modes.split(",")]
        finally:
            if STARTER is not None:
                STARTER.close()
    reference = update_only_rate(args)
    print(f"machine: {platform.processor() or platform.machine()}, {args.threads} threads; batch {args.batch_size}, "
          f"{args.num_workers} loader workers, {args.steps} steps")  # fmt: skip
    print("\n| s' from | update s | loading s | samples/s | update alone, samples/s | of train_throughput's |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in results:
        share = f"{r['samples_per_s'] / reference:.0%}"
        print(f"| {r['mode']} | {r['update_s']:.3f} | {r['data_s']:.3f} | {r['samples_per_s']:.0f} | "
              f"{r['update_only_per_s']:.0f} | {share} |")  # fmt: skip
    print(f"\ntrain_throughput.py's CNN update alone at batch {args.batch_size}: {reference:.0f} samples/s")
    print(json.dumps({"results": results, "train_throughput_cnn_samples_per_s": reference}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
