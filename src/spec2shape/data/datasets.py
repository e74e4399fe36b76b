"""Torch datasets over in-memory arrays loaded from a dataset file.

Items follow the batch contract of ``docs/architecture.md``: ``{"vertices": (n, d) float32}``
(mesh mode) or ``{"points": (p, d) float32}`` (point-cloud mode), plus ``"evals"`` (k,) float32
(λ1..λk) and ``"index"`` () int64, the shape's row in the file.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
import torch
from torch.utils.data import Dataset, Sampler

from spec2shape.errors import InputError


class MeshSpectrumDataset(Dataset):
    """Shapes in correspondence with their spectra.

    Parameters
    ----------
    vertices : (N, n, d) float32 array
        Vertices of every shape in the file.
    evals : (N, k) float array
        λ1..λk of every shape.
    rows : (N_s,) int array
        File rows in this dataset (e.g. the train split).
    """

    def __init__(self, vertices: np.ndarray, evals: np.ndarray, rows: np.ndarray):
        self.vertices = torch.as_tensor(np.asarray(vertices, dtype=np.float32))
        self.evals = torch.as_tensor(np.asarray(evals, dtype=np.float32))
        self.rows = torch.as_tensor(np.asarray(rows, dtype=np.int64))

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        row = self.rows[i]
        return {"vertices": self.vertices[row], "evals": self.evals[row], "index": row}


class PointSpectrumDataset(Dataset):
    """Point clouds with their spectra.

    Points are ``n_points`` of the source points of each shape (stored point clouds, or the
    mesh vertices): a fixed subset drawn once from ``seed`` — the same subset for every shape
    when the source is an (N, P, d) array, so points stay in correspondence as in the paper's
    vertex-index file — or, when the item index is an ``(i, epoch)`` pair (see
    :class:`EpochSampler`), a fresh subset per shape and epoch drawn from (seed, epoch, row).

    Parameters
    ----------
    source : (N, P, d) float32 array or list of N (P_i, d) arrays
        Candidate points of every shape in the file.
    evals : (N, k) float array
        λ1..λk of every shape.
    rows : (N_s,) int array
        File rows in this dataset.
    n_points : int, optional
        Points per item; None takes all P source points (array source only).
    seed : int
        Seed of the fixed subset and of the per-epoch resampling.
    """

    def __init__(
        self,
        source: np.ndarray | Sequence[np.ndarray],
        evals: np.ndarray,
        rows: np.ndarray,
        n_points: int | None = None,
        seed: int = 0,
    ):
        self.source = source
        self.evals = torch.as_tensor(np.asarray(evals, dtype=np.float32))
        self.rows = np.asarray(rows, dtype=np.int64)
        self.seed = int(seed)
        self.shared = isinstance(source, np.ndarray)
        counts = [source.shape[1]] if self.shared else [len(source[r]) for r in self.rows]
        if n_points is None and not self.shared:
            raise InputError("n_points is required when shapes have different point counts")
        self.n_points = int(n_points if n_points is not None else counts[0])
        if self.n_points > min(counts, default=self.n_points):
            raise InputError(
                f"n_points={self.n_points} exceeds the {min(counts)} points "
                "available in the smallest shape"
            )
        self.fixed = (
            self._draw(counts[0], (self.seed,))
            if self.shared and self.n_points < counts[0]
            else None
        )

    def _draw(self, total: int, key: tuple[int, ...]) -> np.ndarray:
        return np.sort(np.random.default_rng(key).choice(total, self.n_points, replace=False))

    def __len__(self) -> int:
        return len(self.rows)

    def points(self, row: int, epoch: int | None = None) -> np.ndarray:
        """(n_points, d) float32 points of file row ``row`` (fixed subset when epoch is None)."""
        pts = self.source[row]
        if epoch is not None:
            return pts[self._draw(len(pts), (self.seed, int(epoch), int(row)))]
        if self.shared:
            return pts if self.fixed is None else pts[self.fixed]
        if len(pts) == self.n_points:
            return pts
        return pts[self._draw(len(pts), (self.seed, int(row)))]

    def __getitem__(self, item: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        i, epoch = item if isinstance(item, tuple) else (item, None)
        row = int(self.rows[i])
        points = np.ascontiguousarray(self.points(row, epoch), dtype=np.float32)
        return {
            "points": torch.from_numpy(points),
            "evals": self.evals[row],
            "index": torch.tensor(row, dtype=torch.int64),
        }


class EpochSampler(Sampler):
    """Sequential or shuffled order that changes with the epoch.

    Lightning calls :meth:`set_epoch` before each epoch; without it the epoch advances on each
    pass. With ``with_epoch`` the sampler yields ``(i, epoch)`` so that datasets can resample
    per epoch, which also works inside persistent DataLoader workers.
    """

    def __init__(self, n: int, *, shuffle: bool, seed: int = 0, with_epoch: bool = False):
        self.n, self.shuffle, self.seed, self.with_epoch = n, shuffle, seed, with_epoch
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self.n

    def __iter__(self) -> Iterator[int | tuple[int, int]]:
        epoch = self.epoch
        self.epoch += 1
        order = (
            np.random.default_rng((self.seed, epoch)).permutation(self.n)
            if self.shuffle
            else np.arange(self.n)
        )
        for i in order.tolist():
            yield (i, epoch) if self.with_epoch else i
