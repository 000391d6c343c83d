"""Writers for videos (mp4, H.264 via PyAV), image grids and point-cloud figures (PNG)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def write_video(path: str | Path, frames: list[np.ndarray], fps: int = 60) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, np.stack(frames), plugin="pyav", fps=fps, codec="libx264")
    return path


def side_by_side(left: list[np.ndarray], right: list[np.ndarray]) -> list[np.ndarray]:
    """Pair two frame lists (the shorter one holds its last frame)."""
    n = max(len(left), len(right))
    pick = lambda frames, i: frames[min(i, len(frames) - 1)]  # noqa: E731
    return [np.concatenate([pick(left, i), pick(right, i)], axis=1) for i in range(n)]


def write_grid(path: str | Path, frames: list[np.ndarray], columns: int = 4) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [frames[i:i + columns] for i in range(0, len(frames), columns)]
    blank = np.zeros_like(frames[0])
    rows = [np.concatenate(r + [blank] * (columns - len(r)), axis=1) for r in rows]
    iio.imwrite(path, np.concatenate(rows, axis=0))
    return path


def write_point_cloud_png(path: str | Path, clouds: list[np.ndarray], titles: list[str]) -> Path:
    """One 3-D scatter per cloud (N, 3), world frame, metres."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(4 * len(clouds), 4))
    for i, (cloud, title) in enumerate(zip(clouds, titles)):
        ax = fig.add_subplot(1, len(clouds), i + 1, projection="3d")
        ax.scatter(cloud[:, 0], cloud[:, 1], cloud[:, 2], s=1, c=cloud[:, 2], cmap="viridis")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
