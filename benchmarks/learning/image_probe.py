"""Does the camera tell an image policy what it needs? Regression probes on an image prior dataset.

An image ariel policy can only move towards the task's object if its CNN finds the object in the camera frame.
This probe measures whether it does, apart from AWAC, the critics and the sim: networks of the policy's own
classes (``networks.py``: the paper's CNN, the trunks) are fitted by regression (Adam, mean squared error) on
the dataset's frames, and scored on held-out episodes (every tenth) by R^2 per action dimension:

- ``arm state``: the arm's state and the task vector only, the floor any input must beat;
- ``camera + arm state``: the paper's CNN (random crop ``--crop_pad``) beside the same inputs, what the image
  policy sees;
- ``arm state + object poses``: the environment state added (the state recipe's inputs), the ceiling;
- ``camera -> object poses``: the CNN (with the task vector) regressing the target object's and the container's
  xy, which says whether it localises them at all.

The x/y action dimensions are the ones that need the object: if ``camera + arm state`` stays at ``arm state``,
the CNN has not used the image. ``--policy`` adds a trained policy's own mean actions on dataset frames (through
its saved processors), also with the images and the arm states shuffled across the batch: a policy whose R^2
does not drop when the images are shuffled ignores them.

    python benchmarks/learning/image_probe.py --dataset /tmp/rc/sweep/data/prior_image_prior-0e90d23c \\
        --policy /tmp/rc/sweep/offline/prior_image_prior_robot_images-d91e1f64/checkpoints/last/pretrained_model
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

DIMS = ("x", "y", "z", "roll", "pitch", "yaw", "gripper")
POSE_DIMS = {"target x": 0, "target y": 1, "container x": 7, "container y": 8}  # scene.environment_state's order


def load_frames(root: Path, max_frames: int) -> dict[str, np.ndarray]:
    """The dataset's frames, images decoded to (N, 3, H, W) uint8; episodes kept whole up to ``max_frames``."""
    import pyarrow.parquet as pq
    from PIL import Image

    files = sorted((root / "data").glob("*/*.parquet"))
    if not files:
        raise SystemExit(f"image_probe: {root} has no data/*/*.parquet: give a LeRobotDataset's root")
    names = pq.read_schema(files[0]).names
    camera = next((n for n in names if n.startswith("observation.images.")), None)
    if camera is None:
        raise SystemExit(f"image_probe: {root} has no camera column (collect with ariel-collect --with_images=true)")
    columns = [camera, "observation.state", "action", "task_index", "episode_index"]
    has_poses = "observation.environment_state" in names
    columns += ["observation.environment_state"] * has_poses
    parts: dict[str, list] = {c: [] for c in columns}
    n = 0
    for f in files:
        table = pq.read_table(f, columns=columns)
        for c in columns:
            col = table.column(c)
            if c == camera:
                parts[c].append(np.stack([np.asarray(Image.open(io.BytesIO(x["bytes"]))) for x in col.to_pylist()]))
            elif c in ("task_index", "episode_index"):
                parts[c].append(col.to_numpy())
            else:
                parts[c].append(np.stack(col.to_numpy(zero_copy_only=False)).astype(np.float32))
        n += table.num_rows
        if n >= max_frames:
            break
    out = {c: np.concatenate(v) for c, v in parts.items()}
    out["image"] = out.pop(camera).transpose(0, 3, 1, 2).copy()
    out["camera"] = camera
    return out


def r2(pred: torch.Tensor, target: torch.Tensor) -> np.ndarray:
    var = ((target - target.mean(0)) ** 2).mean(0).clamp_min(1e-8)
    return (1 - ((pred - target) ** 2).mean(0) / var).numpy()


def fit(name, net, inputs, target, train, test, args, progress) -> list[dict]:
    """Adam on the mean squared error over random batches of ``train``; R^2 on ``test`` every eval_every steps."""
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    rng = np.random.default_rng(args.seed)
    curve = []
    for step in range(1, args.steps + 1):
        ix = torch.from_numpy(rng.choice(train, args.batch_size))
        net.train()
        loss = ((net(*inputs(ix)) - target[ix]) ** 2).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        progress.update(1)
        if step % args.eval_every == 0 or step == args.steps:
            net.eval()
            with torch.no_grad():
                pred = torch.cat([net(*inputs(test[i:i + 512])) for i in range(0, len(test), 512)])
            curve.append({"row": name, "step": step, "r2": r2(pred, target[test]).round(3).tolist()})
    return curve


def policy_rows(policy_path: Path, dataset: Path, frames: int, seed: int) -> list[dict]:
    """A trained policy's mean actions on dataset frames, as deployed and with one input shuffled."""
    import lerobot_policy_ariel  # noqa: F401  (registers the ariel policy)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    policy = ARIELPolicy.from_pretrained(policy_path)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(policy_path))
    ds = LeRobotDataset("local/image_probe", root=dataset)
    rng = np.random.default_rng(seed)
    rows = [ds[int(i)] for i in rng.choice(len(ds), min(frames, len(ds)), replace=False)]
    keys = [policy.camera_key, *policy.state_keys, "action"]
    batch = {k: torch.stack([r[k] for r in rows]) for k in keys}
    batch["task"] = [r["task"] for r in rows]
    action = batch["action"].clone()
    ready = pre(batch)
    out = []
    perm = torch.from_numpy(rng.permutation(len(rows)))
    for label, shuffled in (("as deployed", None), ("images shuffled", policy.camera_key),
                            ("arm states shuffled", "observation.state")):  # fmt: skip
        b = dict(ready)
        if shuffled is not None:
            b[shuffled] = ready[shuffled][perm]
        with torch.no_grad():
            mean = post(policy.select_action(b))
        out.append({"row": f"the policy, {label}", "frames": len(rows), "r2": r2(mean, action).round(3).tolist()})
    return out


def plot(curves: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, (title, dims) in zip(axes, (("action x, y (need the object)", (0, 1)),
                                        ("object poses from the camera", None))):  # fmt: skip
        for name in dict.fromkeys(c["row"] for c in curves):
            pts = [c for c in curves if c["row"] == name]
            if (dims is None) != name.startswith("camera ->"):
                continue
            ys = [np.mean([p["r2"][d] for d in (dims or range(len(p["r2"])))]) for p in pts]
            ax.plot([p["step"] for p in pts], ys, marker="o", label=name)
        ax.set(title=title, xlabel="step", ylabel="held-out R^2 (mean)")
        ax.axhline(0, color="grey", lw=0.5)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, required=True, help="an image prior dataset's root")
    ap.add_argument("--policy", type=Path, help="a trained ariel image policy (pretrained_model folder) to score")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--batch_size", type=int, default=128)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--crop_pad", type=int, default=4)
    ap.add_argument("--eval_every", type=int, default=500)
    ap.add_argument("--max_frames", type=int, default=100_000)
    ap.add_argument("--policy_frames", type=int, default=512)
    ap.add_argument("--rows", default="state,camera,poses,localise", help="which probes (comma-separated)")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("outputs/image_probe"))
    args = ap.parse_args(argv)
    from tqdm import tqdm

    from lerobot_ariel.policies.ariel.networks import ConvEncoder, ObservationNet

    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    t0 = time.time()
    d = load_frames(args.dataset, args.max_frames)
    print(f"{len(d['action'])} frames of {len(np.unique(d['episode_index']))} episodes ({d['camera']}, "
          f"{d['image'].shape[-1]} px) loaded in {time.time() - t0:.0f} s", flush=True)  # fmt: skip
    state = d["observation.state"]
    state = torch.from_numpy((state - state.mean(0)) / (state.std(0) + 1e-6))
    task = torch.eye(int(d["task_index"].max()) + 1)[torch.from_numpy(d["task_index"])]
    arm = torch.cat([state, task], -1)
    image = torch.from_numpy(d["image"])
    action = torch.from_numpy(d["action"])
    test_mask = d["episode_index"] % 10 == 0
    train, test = np.flatnonzero(~test_mask), np.flatnonzero(test_mask)[:4000]
    if len(train) == 0 or len(test) == 0:
        raise SystemExit("image_probe: needs at least 2 episodes, one in ten of them held out (episode index % 10 == 0)")
    size = image.shape[-1]

    def cnn_net(flat_dim: int, out_dim: int) -> ObservationNet:
        return ObservationNet(ConvEncoder(size, [16, 16, 16], 3, [2, 2, 1], args.crop_pad), flat_dim,
                              [1024, 512, 256], out_dim, 1e-3)  # fmt: skip

    def pixels(ix):
        return image[ix].float() / 255

    probes = {
        "state": ("arm state", lambda: ObservationNet(None, arm.shape[1], [256, 256, 256], 7, 1e-3),
                  lambda ix: (None, arm[ix]), action),
        "camera": ("camera + arm state", lambda: cnn_net(arm.shape[1], 7), lambda ix: (pixels(ix), arm[ix]), action),
    }  # fmt: skip
    if "observation.environment_state" in d:
        env = d["observation.environment_state"]
        poses = torch.from_numpy((env - env.mean(0)) / (env.std(0) + 1e-6))
        with_poses = torch.cat([arm, poses], -1)
        pose_target = torch.from_numpy(env[:, list(POSE_DIMS.values())])
        probes["poses"] = ("arm state + object poses", lambda: ObservationNet(None, with_poses.shape[1],
                           [256, 256, 256], 7, 1e-3), lambda ix: (None, with_poses[ix]), action)  # fmt: skip
        probes["localise"] = ("camera -> object poses", lambda: cnn_net(task.shape[1], len(POSE_DIMS)),
                              lambda ix: (pixels(ix), task[ix]), pose_target)  # fmt: skip
    chosen = [r.strip() for r in args.rows.split(",") if r.strip()]
    unknown = sorted(set(chosen) - {"state", "camera", "poses", "localise"})
    if unknown:
        raise SystemExit(f"image_probe: unknown --rows {unknown}; choose from state, camera, poses, localise")
    chosen = [r for r in chosen if r in probes]  # the pose rows need observation.environment_state
    curves: list[dict] = []
    timings = {}
    with tqdm(total=args.steps * len(chosen), desc="probes", unit="step", mininterval=2) as progress:
        for key in chosen:
            name, make, inputs, target = probes[key]
            t = time.time()
            curves += fit(name, make(), inputs, target, train, test, args, progress)
            timings[name] = time.time() - t
    finals = [c for c in curves if c["step"] == args.steps]
    if args.policy is not None:
        finals += policy_rows(args.policy, args.dataset, args.policy_frames, args.seed)

    on_policy = f"; the policy rows on {args.policy_frames} dataset frames" if args.policy is not None else ""
    print(f"\nheld-out R^2 after {args.steps} steps at batch {args.batch_size} ({len(train)} training frames, "
          f"{len(test)} held-out){on_policy}\n")  # fmt: skip
    print("| probe | " + " | ".join(DIMS) + " |")
    print("|---" * (len(DIMS) + 1) + "|")
    for row in finals:
        if row["row"].startswith("camera ->"):
            continue
        print(f"| {row['row']} | " + " | ".join(f"{v:.2f}" for v in row["r2"]) + " |")
    for row in finals:
        if row["row"].startswith("camera ->"):
            print("\n| camera -> | " + " | ".join(POSE_DIMS) + " |")
            print("|---" * (len(POSE_DIMS) + 1) + "|")
            print("| R^2 | " + " | ".join(f"{v:.2f}" for v in row["r2"]) + " |")
    print("\n" + ", ".join(f"{k}: {v:.0f} s" for k, v in timings.items()))
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"dataset": str(args.dataset), "policy": args.policy and str(args.policy), "steps": args.steps,
              "batch_size": args.batch_size, "lr": args.lr, "crop_pad": args.crop_pad, "curves": curves,
              "final": finals, "seconds": timings, "machine": f"{platform.processor() or platform.machine()}, "
              f"{os.cpu_count()} cores", "date": time.strftime("%Y-%m-%d")}  # fmt: skip
    (args.out / "image_probe.json").write_text(json.dumps(result, indent=2))
    plot(curves, args.out / "image_probe.png")
    print(f"wrote {args.out / 'image_probe.json'} and {args.out / 'image_probe.png'}")


if __name__ == "__main__":
    main()
