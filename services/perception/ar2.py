"""Second-order auto-regressive motion models for fingertip prediction (thesis Eq 5.19–5.22).

Eq 5.19, q_t − q̄ = A_1 (q_{t−1} − q̄) + A_2 (q_{t−2} − q̄) + b_0 ω, is fitted by least
squares (Blake & Isard 2000) to training sequences with each sequence's own mean as q̄;
b_0 is the residual standard deviation. Two models are used:

* the *link* model, D = N: the lengths ‖v^{j,j+1}‖ of the vectors between neighbouring
  fingertips j and j+1 mod N (Eq 5.20), which captures the coupled opening and closing;
* the *mean* model, D = 2: the mean fingertip position, which captures hand motion.

The displacement of finger j (Eq 5.21–5.22) is the mean model's predicted displacement
plus the link model's: a predicted relative change Δq_j / q_j of link j moves its two
ends apart along v^{j,j+1}, half each. (The thesis's Eq 5.21 writes this with the
opposite sign and without the halves; we use the form that reproduces the predicted link
lengths to first order.)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_PARAMETERS = Path(__file__).resolve().parent / "params" / "ar2.npz"


@dataclass(frozen=True)
class AR2:
    """q_t − q̄ = A1 (q_{t−1} − q̄) + A2 (q_{t−2} − q̄) + b0 ω."""

    A1: np.ndarray
    A2: np.ndarray
    b0: np.ndarray

    def predict(self, q1: np.ndarray, q2: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """The expected q_t from q_{t−1} = ``q1``, q_{t−2} = ``q2`` around ``mean``."""
        return mean + self.A1 @ (q1 - mean) + self.A2 @ (q2 - mean)

    @staticmethod
    def constant_velocity(dim: int, damping: float = 0.8) -> "AR2":
        """A damped constant-velocity model: q_t = q_{t−1} + damping (q_{t−1} − q_{t−2})."""
        eye = np.eye(dim)
        return AR2((1 + damping) * eye, -damping * eye, np.ones(dim))


def fit_ar2(sequences: list[np.ndarray], ridge: float = 1e-6) -> AR2:
    """Least-squares AR(2) fit (Eq 5.19) to sequences (T_i, D), each centred on its own mean."""
    rows, targets = [], []
    for seq in sequences:
        seq = np.asarray(seq, np.float64)
        if len(seq) < 3:
            continue
        c = seq - seq.mean(axis=0)
        rows.append(np.hstack([c[1:-1], c[:-2]]))
        targets.append(c[2:])
    if not rows:
        raise ValueError("AR(2) training needs at least one sequence of three or more frames")
    X, Y = np.vstack(rows), np.vstack(targets)
    dim = Y.shape[1]
    W = np.linalg.solve(X.T @ X + ridge * np.eye(2 * dim), X.T @ Y).T  # (D, 2D)
    residual = Y - X @ W.T
    return AR2(W[:, :dim], W[:, dim:], residual.std(axis=0))


def link_lengths(tips: np.ndarray) -> np.ndarray:
    """q'(j) = ‖p_{j+1 mod N} − p_j‖ (Eq 5.20) for tips (..., N, 2)."""
    return np.linalg.norm(np.roll(tips, -1, axis=-2) - tips, axis=-1)


@dataclass(frozen=True)
class FingertipMotionModel:
    """The link and mean models of §5.3.5 Prediction and the displacement they imply (Eq 5.21–5.22)."""

    links: AR2
    mean: AR2

    def displacement(self, tips1: np.ndarray, tips2: np.ndarray, link_mean: np.ndarray) -> np.ndarray:
        """Predicted per-finger displacement (N, 2) from the last two estimates (N, 2) each."""
        m1, m2 = tips1.mean(axis=0), tips2.mean(axis=0)
        mean_step = self.mean.predict(m1, m2, m1) - m1  # A1 + A2 ≈ I makes the mean irrelevant
        q1, q2 = link_lengths(tips1), link_lengths(tips2)
        q_pred = self.links.predict(q1, q2, link_mean)
        rel = (q_pred - q1) / np.maximum(q1, 1e-6)
        v = np.roll(tips1, -1, axis=0) - tips1  # v^{j, j+1}
        move = 0.5 * rel[:, None] * v
        local = np.roll(move, 1, axis=0) - move  # pushed by link j−1, pulled back by link j
        return mean_step[None, :] + local

    def save(self, path: Path = DEFAULT_PARAMETERS) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, links_A1=self.links.A1, links_A2=self.links.A2, links_b0=self.links.b0,
                 mean_A1=self.mean.A1, mean_A2=self.mean.A2, mean_b0=self.mean.b0)

    @staticmethod
    def load(path: Path = DEFAULT_PARAMETERS) -> "FingertipMotionModel":
        """The shipped parameters, or a damped constant-velocity model if none were trained."""
        if not Path(path).exists():
            return FingertipMotionModel(AR2.constant_velocity(5), AR2.constant_velocity(2))
        z = np.load(path)
        return FingertipMotionModel(AR2(z["links_A1"], z["links_A2"], z["links_b0"]),
                                    AR2(z["mean_A1"], z["mean_A2"], z["mean_b0"]))

    @staticmethod
    def train(sequences: list[np.ndarray]) -> "FingertipMotionModel":
        """Fit both models to fingertip sequences (T_i, N, 2) in pixels."""
        return FingertipMotionModel(
            fit_ar2([link_lengths(s) for s in sequences]),
            fit_ar2([np.asarray(s).mean(axis=1) for s in sequences]),
        )
