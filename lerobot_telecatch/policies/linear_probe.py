"""Linear probes on frozen features (issue 14: what f^g knows). Pure functions on arrays.

Shapes: N samples, D feature dims, K targets / classes. Features are standardised with the training rows'
mean and std (``Standardiser``); a probe is fitted on training rows and scored on held-out rows.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Standardiser:
    mean: np.ndarray  # (D,)
    std: np.ndarray   # (D,), 1 where a feature is constant

    @classmethod
    def fit(cls, x: np.ndarray) -> Standardiser:
        std = x.std(0)
        return cls(x.mean(0), np.where(std > 1e-8, std, 1.0))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) / self.std


def ridge_fit(x: np.ndarray, y: np.ndarray, l2: float = 1.0) -> np.ndarray:
    """Least squares with an L2 penalty on the weights (not the bias): (N, D), (N, K) -> (D + 1, K)."""
    xb = np.hstack([x, np.ones((len(x), 1))])
    reg = l2 * np.eye(xb.shape[1])
    reg[-1, -1] = 0.0
    return np.linalg.solve(xb.T @ xb + reg, xb.T @ y)


def ridge_predict(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    return x @ w[:-1] + w[-1]


def r2_score(y: np.ndarray, pred: np.ndarray) -> float:
    """1 - SSE / SST over all target columns together (each column about its own mean)."""
    sst = ((y - y.mean(0)) ** 2).sum()
    return float(1.0 - ((y - pred) ** 2).sum() / sst) if sst > 0 else float("nan")


def logistic_fit(x: np.ndarray, labels: np.ndarray, n_classes: int, l2: float = 1e-3, iters: int = 200,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Multinomial logistic regression by L-BFGS (weights (D, K), bias (K,)); loss = mean cross-entropy +
    l2 * |W|^2. Deterministic for a seed."""
    g = torch.Generator().manual_seed(seed)
    xt = torch.as_tensor(x, dtype=torch.float64)
    yt = torch.as_tensor(labels, dtype=torch.long)
    w = (0.01 * torch.randn(x.shape[1], n_classes, generator=g, dtype=torch.float64)).requires_grad_()
    b = torch.zeros(n_classes, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w, b], max_iter=iters, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(xt @ w + b, yt) + l2 * w.pow(2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return w.detach().numpy(), b.detach().numpy()


def logistic_accuracy(w: np.ndarray, b: np.ndarray, x: np.ndarray, labels: np.ndarray) -> float:
    return float(((x @ w + b).argmax(1) == labels).mean())


def rotation_matrices(quats: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> (N, 9) row-major rotation matrices (sign-free targets)."""
    w, x, y, z = (quats / np.linalg.norm(quats, axis=1, keepdims=True)).T
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


def rotation_angle_error_deg(true_mats: np.ndarray, pred_mats: np.ndarray) -> np.ndarray:
    """Angle (deg) between each true rotation and the nearest rotation to the predicted 3x3 (SVD
    projection onto SO(3)). (N, 9), (N, 9) -> (N,)."""
    u, _, vt = np.linalg.svd(pred_mats.reshape(-1, 3, 3))
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, -1] *= d[:, None]
    proj = u @ vt
    rel = np.einsum("nij,nik->njk", true_mats.reshape(-1, 3, 3), proj)
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    return np.degrees(np.arccos(cos))
