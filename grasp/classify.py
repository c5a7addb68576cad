"""Grasp-type classification of demonstrations (thesis §7.4.1, after Do et al. 2009 and
Fischer et al. 2011).

Fingertip configurations (15-D: five in-hand fingertips, normalised to the reference hand)
are projected onto a 2-D latent space found by PCA over the stored demonstrations (§4.1.1).
A demonstration becomes a fixed-length feature: its latent trajectory from Tstart to Tend
resampled at :data:`N_FEATURE_POINTS` equally spaced instants of normalised time.

Per known primitive one binary ``sklearn.svm.SVC`` is trained, with that primitive's
demonstrations as positives and all others as negatives; while only one primitive exists,
a ``OneClassSVM`` takes its place. A new demonstration is put to every model. A model
*reacts* when its decision value is positive and the demonstration lies within the support
of that primitive's own demonstrations (a ``OneClassSVM`` on its positives; a binary SVM
alone also reacts far away from all training data, which would hide new grasp types). The
decisions are fused by taking the reacting model with the largest decision value; if no model
reacts, the demonstration shows a new grasp (§7.4.1: "if no model reacts, a new grasp
primitive is created").

The classifier state (stored features, labels, meta parameters) serialises to plain JSON
(:meth:`GraspClassifier.to_dict`); models are refitted deterministically on load.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.decomposition import PCA
from sklearn.svm import SVC, OneClassSVM

N_FEATURE_POINTS = 16
"""Samples of the latent trajectory in the fixed-length feature."""
STATE_VERSION = 1


def resample_trajectory(G: np.ndarray, n_points: int = N_FEATURE_POINTS) -> np.ndarray:
    """(T, 5, 3) segmented in-hand fingertips → (n_points, 15) configurations at equally
    spaced instants of normalised time (linear interpolation)."""
    G = np.asarray(G, dtype=float)
    if G.ndim != 3 or G.shape[1:] != (5, 3) or len(G) < 2:
        raise ValueError(f"expected (T>=2, 5, 3) fingertip trajectory, got {G.shape}")
    if not np.isfinite(G).all():
        raise ValueError("fingertip trajectory contains NaN or inf")
    flat = G.reshape(len(G), 15)
    s = np.linspace(0.0, 1.0, len(G))
    q = np.linspace(0.0, 1.0, n_points)
    return np.stack([np.interp(q, s, flat[:, j]) for j in range(15)], axis=1)


@dataclass
class Classification:
    """Outcome of :meth:`GraspClassifier.classify`."""

    primitive_id: str | None
    """The primitive whose model reacted most strongly, None for a new grasp."""
    decisions: dict[str, float]
    """Decision value of every model."""
    reacting: list[str] = field(default_factory=list)

    @property
    def is_new(self) -> bool:
        return self.primitive_id is None


@dataclass
class ClassifierConfig:
    n_points: int = N_FEATURE_POINTS
    C: float = 100.0
    """SVC soft-margin constant."""
    gamma: float = 4.0
    """RBF width on standardised latent features (1 / feature dimension scale)."""
    nu: float = 0.05
    """OneClassSVM nu: fraction of a primitive's own demonstrations allowed outside."""
    support_margin: float = 0.1
    """A model reacts only if its one-class support value exceeds the lowest value among the
    primitive's own demonstrations minus ``support_margin`` times the model's offset rho."""

    def to_dict(self) -> dict:
        return dict(vars(self))


class GraspClassifier:
    """Multi-model SVM classifier over stored demonstrations (one model per primitive)."""

    def __init__(self, config: ClassifierConfig | None = None) -> None:
        self.config = config or ClassifierConfig()
        self._trajectories: list[np.ndarray] = []
        self._labels: list[str] = []
        self._pca: PCA | None = None
        self._scale: np.ndarray | None = None
        self._binary: dict[str, SVC | OneClassSVM] = {}
        self._support: dict[str, OneClassSVM] = {}
        self._floor: dict[str, float] = {}

    @property
    def primitives(self) -> list[str]:
        return sorted(set(self._labels))

    @property
    def n_demonstrations(self) -> int:
        return len(self._labels)

    def add(self, primitive_id: str, G: np.ndarray, refit: bool = True) -> None:
        """Store a segmented, normalised (T, 5, 3) in-hand fingertip trajectory as a
        demonstration of ``primitive_id`` and retrain."""
        if not isinstance(primitive_id, str) or not primitive_id:
            raise ValueError("primitive_id must be a non-empty string")
        self._trajectories.append(resample_trajectory(G, self.config.n_points))
        self._labels.append(primitive_id)
        if refit:
            self.fit()

    def latent(self, configurations: np.ndarray) -> np.ndarray:
        """Project (..., 15) fingertip configurations onto the 2-D latent space."""
        if self._pca is None:
            raise RuntimeError("classifier has no demonstrations yet")
        c = np.asarray(configurations, dtype=float)
        return self._pca.transform(c.reshape(-1, 15)).reshape(c.shape[:-1] + (2,))

    def feature(self, G: np.ndarray) -> np.ndarray:
        """Fixed-length feature of a (T, 5, 3) trajectory: its resampled latent trajectory,
        flattened and scaled by the latent space's per-axis spread."""
        return self._feature_of(resample_trajectory(G, self.config.n_points))

    def _feature_of(self, configs: np.ndarray) -> np.ndarray:
        return (self.latent(configs) / self._scale).ravel()

    def fit(self) -> None:
        """(Re)fit the PCA latent space and one model per primitive on the stored data."""
        if not self._labels:
            raise RuntimeError("classifier has no demonstrations yet")
        frames = np.concatenate(self._trajectories, axis=0)
        self._pca = PCA(n_components=2, svd_solver="full").fit(frames)
        self._scale = np.maximum(np.sqrt(self._pca.explained_variance_), 1e-9)
        X = np.stack([self._feature_of(tr) for tr in self._trajectories])
        y = np.array(self._labels)
        cfg = self.config
        gamma = cfg.gamma / X.shape[1]
        self._binary, self._support, self._floor = {}, {}, {}
        prims = self.primitives
        for p in prims:
            pos = X[y == p]
            support = OneClassSVM(nu=cfg.nu, gamma=gamma).fit(pos)
            self._support[p] = support
            own = support.decision_function(pos)
            self._floor[p] = float(own.min() - cfg.support_margin * abs(float(support.offset_[0])))
            if len(prims) == 1:
                self._binary[p] = support
            else:
                self._binary[p] = SVC(C=cfg.C, gamma=gamma, kernel="rbf",
                                      class_weight="balanced").fit(X, (y == p).astype(int))

    def decisions(self, G: np.ndarray) -> tuple[dict[str, float], dict[str, float]]:
        """Binary decision values and one-class support values of every model for ``G``."""
        if not self._binary:
            raise RuntimeError("classifier has no demonstrations yet")
        f = self.feature(G)[None]
        dec = {p: float(m.decision_function(f)[0]) for p, m in self._binary.items()}
        sup = {p: float(m.decision_function(f)[0]) for p, m in self._support.items()}
        return dec, sup

    def classify(self, G: np.ndarray) -> Classification:
        """Put a segmented, normalised (T, 5, 3) trajectory to every model and fuse."""
        if not self._binary:
            return Classification(primitive_id=None, decisions={})
        dec, sup = self.decisions(G)
        one_class = len(self._binary) == 1  # the binary model is the one-class model itself
        reacting = [p for p in dec
                    if (one_class or dec[p] > 0.0) and sup[p] >= self._floor[p]]
        best = max(reacting, key=lambda p: dec[p]) if reacting else None
        return Classification(primitive_id=best, decisions=dec, reacting=sorted(reacting))

    def to_dict(self) -> dict:
        """Plain-JSON state: stored resampled trajectories, labels and meta parameters."""
        return {"version": STATE_VERSION, "config": self.config.to_dict(),
                "labels": list(self._labels),
                "trajectories": [tr.tolist() for tr in self._trajectories]}

    @classmethod
    def from_dict(cls, data: dict) -> GraspClassifier:
        """Rebuild from :meth:`to_dict` output (refits the models deterministically)."""
        if not isinstance(data, dict) or data.get("version") != STATE_VERSION:
            raise ValueError(f"unsupported classifier state (version {data.get('version')!r}, "
                             f"expected {STATE_VERSION})")
        clf = cls(ClassifierConfig(**data["config"]))
        labels, trajs = data["labels"], data["trajectories"]
        if len(labels) != len(trajs):
            raise ValueError("classifier state: labels and trajectories differ in length")
        for label, tr in zip(labels, trajs):
            arr = np.asarray(tr, dtype=float)
            if arr.shape != (clf.config.n_points, 15) or not np.isfinite(arr).all():
                raise ValueError(f"classifier state: bad trajectory of shape {arr.shape}")
            clf._trajectories.append(arr)
            clf._labels.append(str(label))
        if clf._labels:
            clf.fit()
        return clf


def merge_parameters(stored: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Update of a primitive (§7.4.1): the mean of the stored and the new parameter set."""
    stored, new = np.asarray(stored, dtype=float), np.asarray(new, dtype=float)
    if stored.shape != new.shape:
        raise ValueError(f"parameter sets differ in shape: {stored.shape} vs {new.shape}")
    return 0.5 * (stored + new)
