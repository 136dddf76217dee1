"""d3rlpy's AWAC with the paper's CNN, timed per update; run by train_throughput.py in d3rlpy's own venv.

Prints one JSON line (``{"skipped": why}`` when d3rlpy is not installed here). The encoder is the
paper's architecture built through d3rlpy's custom encoder factory: the image (flattened into the observation vector with the task one-hot and robot state, so
that d3rlpy's standard transition batches carry it) goes through 3 conv 3x3/16 with max-pools 2, 2, 1,
the vector part (and the action for a critic) joins at FC 1024-512-256; pad-4 random crop in training.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np
import torch
from torch import nn


def random_crop(images: torch.Tensor, pad: int) -> torch.Tensor:
    b, _, h, w = images.shape
    padded = nn.functional.pad(images, (pad, pad, pad, pad), mode="replicate")
    oy = torch.randint(0, 2 * pad + 1, (b,))
    ox = torch.randint(0, 2 * pad + 1, (b,))
    rows = (oy[:, None] + torch.arange(h))[:, :, None]
    cols = (ox[:, None] + torch.arange(w))[:, None, :]
    return padded.permute(0, 2, 3, 1)[torch.arange(b)[:, None, None], rows, cols].permute(0, 3, 1, 2)


class PaperCNN(nn.Module):
    def __init__(self, size: int, extra_dim: int, crop_pad: int = 4):
        super().__init__()
        self.size, self.crop_pad = size, crop_pad
        layers, c_in, s = [], 3, size
        for pool in (2, 2, 1):
            layers += [nn.Conv2d(c_in, 16, 3, 1, 1), nn.MaxPool2d(pool) if pool > 1 else nn.Identity(), nn.ReLU()]
            c_in, s = 16, s // pool
        self.conv = nn.Sequential(*layers, nn.Flatten())
        dims = [16 * s * s + extra_dim, 1024, 512, 256]
        fc = []
        for a, b in zip(dims[:-1], dims[1:], strict=True):
            fc += [nn.Linear(a, b), nn.ReLU()]
        self.fc = nn.Sequential(*fc)

    def forward(self, x: torch.Tensor, action: torch.Tensor | None = None) -> torch.Tensor:
        n = 3 * self.size * self.size
        img = x[:, :n].reshape(-1, 3, self.size, self.size)
        if self.training:
            img = random_crop(img, self.crop_pad)
        extra = x[:, n:] if action is None else torch.cat([x[:, n:], action], -1)
        return self.fc(torch.cat([self.conv(img), extra], -1))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--image_size", type=int, default=48)
    ap.add_argument("--extra_dim", type=int, default=32)  # task one-hot 16 + robot state 16
    ap.add_argument("--batch_size", type=int, default=512)
    ap.add_argument("--updates", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    try:
        import d3rlpy
    except ImportError:
        print(json.dumps({"skipped": f"d3rlpy is not installed in {sys.executable}'s environment"}))
        return
    from d3rlpy.models.encoders import EncoderFactory, register_encoder_factory
    from d3rlpy.models.torch import Encoder, EncoderWithAction

    size, extra_dim = args.image_size, args.extra_dim

    class StateEncoder(Encoder):
        def __init__(self):
            super().__init__()
            self.net = PaperCNN(size, extra_dim)

        def forward(self, x):
            return self.net(x)

    class StateActionEncoder(EncoderWithAction):
        def __init__(self, action_size: int):
            super().__init__()
            self.net = PaperCNN(size, extra_dim + action_size)

        def forward(self, x, action):
            return self.net(x, action)

    @dataclasses.dataclass()
    class PaperCNNFactory(EncoderFactory):
        def create(self, observation_shape):
            return StateEncoder()

        def create_with_action(self, observation_shape, action_size, discrete_action=False):
            return StateActionEncoder(action_size)

        @staticmethod
        def get_type() -> str:
            return "ariel_paper_cnn"

    register_encoder_factory(PaperCNNFactory)

    n, obs_dim, act_dim = 4 * args.batch_size, 3 * size * size + extra_dim, 7
    rng = np.random.default_rng(0)
    observations = rng.random((n, obs_dim), dtype=np.float32)
    actions = rng.uniform(-1, 1, (n, act_dim)).astype(np.float32)
    rewards = (rng.random(n) > 0.7).astype(np.float32)
    terminals = np.zeros(n, dtype=np.float32)
    timeouts = np.zeros(n, dtype=np.float32)
    timeouts[39::40] = 1.0
    dataset = d3rlpy.dataset.MDPDataset(observations, actions, rewards, terminals, timeouts=timeouts)

    algo = d3rlpy.algos.AWACConfig(
        actor_encoder_factory=PaperCNNFactory(),
        critic_encoder_factory=PaperCNNFactory(),
        batch_size=args.batch_size,
        gamma=0.9666,
        tau=5e-3,
        lam=0.01,
        actor_learning_rate=3e-4,
        critic_learning_rate=3e-4,
        n_critics=2,
    ).create(device="cpu:0")
    algo.build_with_dataset(dataset)
    params = sum(p.numel() for p in algo.impl.policy.parameters()) + sum(
        p.numel() for p in algo.impl.q_function.parameters()
    )
    batch = dataset.sample_transition_batch(args.batch_size)
    times = []
    for i in range(args.warmup + args.updates):
        t = time.perf_counter()
        algo.update(batch)
        if i >= args.warmup:
            times.append(time.perf_counter() - t)
    sec = float(np.median(times))
    print(
        json.dumps(
            {
                "impl": f"d3rlpy {d3rlpy.__version__} AWAC",
                "seconds_per_update": sec,
                "samples_per_s": args.batch_size / sec,
                "trainable_params": params,
                "torch": torch.__version__,
            }
        )
    )


if __name__ == "__main__":
    main()
