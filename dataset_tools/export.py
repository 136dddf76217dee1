"""Export one episode of a dataset's camera to a video file, to look at the data."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np

from .inspect import DatasetError


def export_episode(ds, episode: int, output: Path, camera: str | None = None) -> int:
    cams = [k for k in ds.meta.features if k.startswith("observation.images.")]
    if not cams:
        raise DatasetError(f"{ds.root}: no camera features to export")
    key = f"observation.images.{camera}" if camera else cams[0]
    if key not in cams:
        raise DatasetError(f"{ds.root}: no camera {camera!r}; cameras: {[c.split('.')[-1] for c in cams]}")
    if not 0 <= episode < ds.num_episodes:
        raise DatasetError(f"episode {episode} does not exist; the dataset has episodes 0..{ds.num_episodes - 1}")
    hf = ds.hf_dataset.with_format("numpy")
    rows = np.nonzero(np.asarray(hf["episode_index"]) == episode)[0]
    frames = [(ds[int(i)][key].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8) for i in rows]
    # small datasets images (48x48) are hard to see: upscale to at least 256 px
    scale = max(1, 256 // frames[0].shape[0])
    frames = [np.kron(f, np.ones((scale, scale, 1), dtype=np.uint8)) for f in frames]
    output.parent.mkdir(parents=True, exist_ok=True)
    if output.suffix == ".gif":
        iio.imwrite(output, np.stack(frames), duration=1000 / ds.fps, loop=0)
    else:
        iio.imwrite(output, np.stack(frames), fps=ds.fps, codec="libx264", plugin="pyav")
    return len(frames)
