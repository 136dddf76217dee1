"""The networks of the ariel policy: the paper's CNN, its fully connected trunk, the critics and the actor.

The paper's CNN (appendix table): 3 conv layers 3x3, 16 channels, stride 1, padding 1, each followed by
max-pool (2, 2, 1) and ReLU; its features are concatenated with the extra inputs (task vector, robot
state, and the action for a critic) at the first fully connected layer, FC 1024-512-256 with ReLU, then
the head. Every network has its own encoder, as in the original.
"""

from __future__ import annotations

import torch
from torch import nn

from .awac_losses import log_std_from_param


def random_crop(images: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Pad by ``pad`` pixels (edge-replicated) and crop back to size at a random offset per sample."""
    if pad == 0:
        return images
    b, _, h, w = images.shape
    padded = nn.functional.pad(images, (pad, pad, pad, pad), mode="replicate")
    oy = torch.randint(0, 2 * pad + 1, (b,), device=images.device, generator=generator)
    ox = torch.randint(0, 2 * pad + 1, (b,), device=images.device, generator=generator)
    rows = (oy[:, None] + torch.arange(h, device=images.device))[:, :, None]  # (B, H, 1)
    cols = (ox[:, None] + torch.arange(w, device=images.device))[:, None, :]  # (B, 1, W)
    batch = torch.arange(b, device=images.device)[:, None, None]
    return padded.permute(0, 2, 3, 1)[batch, rows, cols].permute(0, 3, 1, 2)  # (B, C, H, W)


class ConvEncoder(nn.Module):
    def __init__(self, image_size: int, channels: list[int], kernel_size: int, pools: list[int], crop_pad: int):
        super().__init__()
        layers: list[nn.Module] = []
        c_in, size = 3, image_size
        for c_out, pool in zip(channels, pools, strict=True):
            conv = nn.Conv2d(c_in, c_out, kernel_size, stride=1, padding=kernel_size // 2)
            nn.init.xavier_uniform_(conv.weight)
            nn.init.zeros_(conv.bias)
            layers += [conv, nn.MaxPool2d(pool) if pool > 1 else nn.Identity(), nn.ReLU()]
            c_in, size = c_out, size // pool
        self.net = nn.Sequential(*layers, nn.Flatten())
        self.out_dim = c_in * size * size
        self.crop_pad = crop_pad

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        if self.training:
            images = random_crop(images, self.crop_pad)
        return self.net(images)


class Trunk(nn.Module):
    """Fully connected layers with ReLU, then a linear head initialised uniformly in +-init_scale.

    ``layer_norm``: LayerNorm between each hidden layer and its ReLU (RLPD's critics), which bounds how far
    Q can extrapolate to actions the data never took."""

    def __init__(self, in_dim: int, hidden: list[int], out_dim: int, init_scale: float, layer_norm: bool = False):
        super().__init__()
        layers: list[nn.Module] = []
        for h in hidden:
            layers += [nn.Linear(in_dim, h), *([nn.LayerNorm(h)] if layer_norm else []), nn.ReLU()]
            in_dim = h
        self.body = nn.Sequential(*layers)
        self.head = nn.Linear(in_dim, out_dim)
        nn.init.uniform_(self.head.weight, -init_scale, init_scale)
        nn.init.uniform_(self.head.bias, -init_scale, init_scale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))


class ObservationNet(nn.Module):
    """Optional CNN on the image, concatenated with the flat inputs, into a fully connected trunk."""

    def __init__(self, encoder: ConvEncoder | None, flat_dim: int, hidden: list[int], out_dim: int, init_scale: float,
                 layer_norm: bool = False):  # fmt: skip
        super().__init__()
        self.encoder = encoder
        in_dim = flat_dim + (encoder.out_dim if encoder is not None else 0)
        self.trunk = Trunk(in_dim, hidden, out_dim, init_scale, layer_norm)

    def encode(self, image: torch.Tensor | None) -> torch.Tensor | None:
        return None if self.encoder is None else self.encoder(image)

    def head(self, features: torch.Tensor | None, flat: torch.Tensor) -> torch.Tensor:
        return self.trunk(flat if features is None else torch.cat([features, flat], dim=-1))

    def forward(self, image: torch.Tensor | None, flat: torch.Tensor) -> torch.Tensor:
        return self.head(self.encode(image), flat)


class GaussianActor(nn.Module):
    """Diagonal Gaussian, not squashed: mean = tanh(linear), state-independent learned log-std."""

    def __init__(self, net: ObservationNet, action_dim: int, init_log_std_param: float):
        super().__init__()
        self.net = net
        self.log_std_param = nn.Parameter(torch.full((action_dim,), float(init_log_std_param)))

    def forward(self, image: torch.Tensor | None, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean = torch.tanh(self.net(image, flat))
        return mean, log_std_from_param(self.log_std_param).expand_as(mean)

    def sample(self, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
        return mean + torch.randn_like(mean) * log_std.exp()
