"""Receptive Field Weighted Regression (Schaal & Atkeson 1998), the learner of thesis §6.5.

RFWR approximates y = f(x) by locally linear models, each living in a Gaussian receptive
field ``w_k = exp(-1/2 (x - c_k)^T D_k (x - c_k))`` with ``D_k = M_k^T M_k``. The prediction is
the normalised weighted mean ``sum_k w_k yhat_k / sum_k w_k`` with
``yhat_k = beta_k^T [x - c_k; 1]``. Learning is incremental (one sample at a time), each
receptive field on its own, from local information only:

* its linear model by recursive weighted least squares with forgetting factor lambda;
* its distance metric ``M_k`` by gradient descent on the leave-one-out cross-validation error
  plus a penalty ``gamma * sum D_ij^2`` (the memory-trace approximation ``W, E, H, R`` of the
  paper, Eq 3.11–3.14 there);
* a new field at ``x`` when no field is activated above ``w_gen``; of two fields that both
  respond above ``w_prune`` to one input, the narrower is pruned.

All receptive fields are updated together (vectorised over fields).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RFWRConfig:
    """Meta parameters (names of the paper)."""

    init_D: float = 1000.0
    """Initial distance metric (diagonal) of a new field, 1/units(x)^2."""
    w_gen: float = 0.2
    """Add a field when no field is activated above this."""
    w_prune: float = 0.9
    """Prune the narrower of two fields that are both activated above this."""
    penalty: float = 1e-6
    """gamma, the smoothness penalty on D."""
    alpha: float = 1.0
    """Learning rate of the distance metric M."""
    lambda_init: float = 0.99
    lambda_final: float = 0.99999
    lambda_tau: float = 0.99
    """Forgetting factor annealed lambda <- tau lambda + (1 - tau) lambda_final."""
    init_P: float = 100.0
    """Initial inverse covariance of the recursive least squares."""
    w_cutoff: float = 1e-3
    """Fields activated below this are not updated (and do not predict)."""
    max_fields: int = 200


class RFWR:
    """An RFWR model for inputs x in R^d and outputs y in R^q."""

    def __init__(self, d_in: int, d_out: int, config: RFWRConfig | None = None) -> None:
        self.d_in, self.d_out = d_in, d_out
        self.cfg = config or RFWRConfig()
        n = d_in + 1
        self.c = np.zeros((0, d_in))
        self.M = np.zeros((0, d_in, d_in))
        self.beta = np.zeros((0, n, d_out))
        self.P = np.zeros((0, n, n))
        self.W = np.zeros(0)
        self.E = np.zeros(0)
        self.H = np.zeros((0, n, d_out))
        self.R = np.zeros((0, n, n))
        self.lam = np.zeros(0)
        self.n_seen = 0

    @property
    def n_fields(self) -> int:
        return self.c.shape[0]

    @property
    def D(self) -> np.ndarray:
        return np.einsum("kji,kjl->kil", self.M, self.M)

    def activations(self, x: np.ndarray) -> np.ndarray:
        """(K,) receptive field activations w_k(x)."""
        dx = x[None, :] - self.c
        mdx = np.einsum("kij,kj->ki", self.M, dx)
        return np.exp(-0.5 * np.sum(mdx ** 2, axis=1))

    def _add_field(self, x: np.ndarray, y: np.ndarray) -> None:
        n = self.d_in + 1
        M0 = np.sqrt(self.cfg.init_D) * np.eye(self.d_in)
        beta0 = np.zeros((n, self.d_out))
        beta0[-1] = y
        self.c = np.vstack([self.c, x[None]])
        self.M = np.concatenate([self.M, M0[None]])
        self.beta = np.concatenate([self.beta, beta0[None]])
        self.P = np.concatenate([self.P, self.cfg.init_P * np.eye(n)[None]])
        self.W = np.append(self.W, 1e-10)
        self.E = np.append(self.E, 1e-10)
        self.H = np.concatenate([self.H, np.zeros((1, n, self.d_out))])
        self.R = np.concatenate([self.R, np.zeros((1, n, n))])
        self.lam = np.append(self.lam, self.cfg.lambda_init)

    def _remove_field(self, k: int) -> None:
        keep = np.arange(self.n_fields) != k
        for name in ("c", "M", "beta", "P", "W", "E", "H", "R", "lam"):
            setattr(self, name, getattr(self, name)[keep])

    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        """Learn from one sample (x: (d,), y: (q,))."""
        cfg = self.cfg
        x = np.asarray(x, dtype=float).reshape(self.d_in)
        y = np.asarray(y, dtype=float).reshape(self.d_out)
        self.n_seen += 1
        if self.n_fields == 0:
            self._add_field(x, y)
            return
        w_all = self.activations(x)
        idx = np.flatnonzero(w_all > cfg.w_cutoff)
        if idx.size:
            self._update_fields(idx, w_all[idx], x, y)
        if w_all.max() < cfg.w_gen and self.n_fields < cfg.max_fields:
            self._add_field(x, y)
        elif idx.size > 1:
            strong = idx[w_all[idx] > cfg.w_prune]
            if strong.size > 1:
                det = np.linalg.det(self.D[strong])
                self._remove_field(int(strong[np.argmax(det)]))

    def _update_fields(self, idx: np.ndarray, w: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        cfg = self.cfg
        lam = self.lam[idx]
        dx = x[None, :] - self.c[idx]
        xt = np.concatenate([dx, np.ones((idx.size, 1))], axis=1)
        beta, P = self.beta[idx], self.P[idx]
        e_cv = y[None, :] - np.einsum("kn,knq->kq", xt, beta)
        Px = np.einsum("knm,km->kn", P, xt)
        denom = lam / w + np.einsum("kn,kn->k", xt, Px)
        P_new = (P - np.einsum("kn,km->knm", Px, Px) / denom[:, None, None]) / lam[:, None, None]
        Pnx = np.einsum("knm,km->kn", P_new, xt)
        beta_new = beta + w[:, None, None] * np.einsum("kn,kq->knq", Pnx, e_cv)
        e = y[None, :] - np.einsum("kn,knq->kq", xt, beta_new)
        h = w * np.einsum("kn,kn->k", xt, Pnx)
        ee = np.sum(e_cv ** 2, axis=1)
        W_new = lam * self.W[idx] + w
        E_new = lam * self.E[idx] + w * ee
        dJ_dw = (-E_new / W_new ** 2 + (ee
                 - 2.0 * np.einsum("kn,kq,knq->k", Pnx, e, self.H[idx])
                 - 2.0 * np.einsum("kn,km,knm->k", Pnx, Pnx, self.R[idx])) / W_new)
        one_minus_h = np.maximum(1.0 - h, 1e-6)
        self.H[idx] = lam[:, None, None] * self.H[idx] + (w / one_minus_h)[:, None, None] * \
            np.einsum("kn,kq->knq", xt, e_cv)
        self.R[idx] = lam[:, None, None] * self.R[idx] + (w ** 2 * ee / one_minus_h)[:, None, None] * \
            np.einsum("kn,km->knm", xt, xt)
        M = self.M[idx]
        D = np.einsum("kji,kjl->kil", M, M)
        dw_dM = -w[:, None, None] * np.einsum("kij,kj,kl->kil", M, dx, dx)
        dJ2_dM = 4.0 * cfg.penalty * np.einsum("kij,kjl->kil", M, D)
        grad = dJ_dw[:, None, None] * dw_dM + (w / W_new)[:, None, None] * dJ2_dM
        step = cfg.alpha * grad
        limit = 0.1 * np.abs(M).max(axis=(1, 2), keepdims=True) + 1e-12
        self.M[idx] = M - np.clip(step, -limit, limit)
        self.beta[idx], self.P[idx] = beta_new, P_new
        self.W[idx], self.E[idx] = W_new, E_new
        self.lam[idx] = cfg.lambda_tau * lam + (1.0 - cfg.lambda_tau) * cfg.lambda_final

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(n, q) predictions for (n, d) inputs (zeros where no field responds)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        dx = X[:, None, :] - self.c[None]
        mdx = np.einsum("kij,nkj->nki", self.M, dx)
        w = np.exp(-0.5 * np.sum(mdx ** 2, axis=2))
        w = np.where(w > self.cfg.w_cutoff, w, 0.0)
        xt = np.concatenate([dx, np.ones(dx.shape[:2] + (1,))], axis=2)
        yk = np.einsum("nkj,kjq->nkq", xt, self.beta)
        wsum = w.sum(axis=1, keepdims=True)
        return np.einsum("nk,nkq->nq", w, yk) / np.maximum(wsum, 1e-12)

    def fit(self, X: np.ndarray, Y: np.ndarray, epochs: int = 3,
            rng: np.random.Generator | None = None) -> RFWR:
        """Present the samples ``epochs`` times in random order (incremental learning)."""
        rng = rng or np.random.default_rng(0)
        X = np.asarray(X, dtype=float).reshape(len(X), self.d_in)
        Y = np.asarray(Y, dtype=float).reshape(len(Y), self.d_out)
        for _ in range(epochs):
            for i in rng.permutation(len(X)):
                self.update(X[i], Y[i])
        return self
