"""Grasp-type classification of demonstrations (thesis §7.4.1, after Do et al. 2009 and
Fischer et al. 2011).

Fingertip configurations (15-D: five in-hand fingertips, normalised to the reference hand)
are projected onto a 2-D latent space found by PCA over the stored demonstrations (§4.1.1;
fitted on their enclosing phase, :data:`LATENT_FIT_FRACTION`).
A demonstration becomes a fixed-length feature: its latent trajectory from Tstart to Tend
resampled at :data:`N_FEATURE_POINTS` equally spaced instants of normalised time.

Per known primitive one binary ``sklearn.svm.SVC`` is trained, with that primitive's
demonstrations as positives and all others as negatives. A model *reacts* when the
demonstration lies within the support of that primitive's own demonstrations and, while
there are two or more primitives, its binary decision value is positive. The support is
a one-class model that works from a single demonstration on (the learner's regime, where
a primitive has one or two demonstrations; a ``OneClassSVM`` fitted on one or two points
rejects every other demonstration of the same grasp): the latent distance
(:func:`latent_distance`, metres) to the nearest of the primitive's demonstrations is at most
``ClassifierConfig.support_radius``. While only one primitive exists, the support alone is
its model. A binary SVM alone would react far away from all training data too, which would
hide new grasp types. The decisions are fused by taking the reacting model with the largest
decision value; if no model reacts, the demonstration shows a new grasp (§7.4.1: "if no model
reacts, a new grasp primitive is created").

The classifier state (stored features, labels, meta parameters) serialises to plain JSON
(:meth:`GraspClassifier.to_dict`); models are refitted deterministically on load.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.decomposition import PCA
from sklearn.svm import SVC

N_FEATURE_POINTS = 16
"""Samples of the latent trajectory in the fixed-length feature."""
STATE_VERSION = 2
LATENT_FIT_FRACTION = 0.25
"""The PCA is fitted on the configurations of the last quarter of normalised time of every
stored demonstration (the enclosing hand, where the grasp types differ; all start from a
relaxed open hand). On the benchmark's data this raised novelty recall from 0.83 to 0.91 at
the same accuracy as fitting on whole trajectories."""


def latent_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) between two resampled latent trajectories (n, 2): the root mean square of
    the point distances, weighted by normalised time s ∈ [0, 1]. Every demonstration starts
    from a relaxed open hand; the grasp type shows as the fingers enclose the object, so the
    late part counts most (on the classification benchmark's data this weighting separates
    new grasp types from known ones better than equal weights)."""
    w = np.linspace(0.0, 1.0, len(a))
    return float(np.sqrt(np.sum(w * np.sum((a - b) ** 2, axis=-1)) / np.sum(w)))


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
    gamma: float = 1.0
    """RBF width on standardised latent features (divided by the feature dimension)."""
    support_radius: float = 0.010
    """Largest latent distance (m, :func:`latent_distance`) from a primitive's nearest
    demonstration at which its model still reacts. Chosen on the classification benchmark's
    mocap-like data (bench/classification.py, seed 0): 9 / 10 / 11 / 12 / 14 mm gave accuracy
    0.78 / 0.81 / 0.83 / 0.84 / 0.84 and novelty recall 0.92 / 0.91 / 0.86 / 0.81 / 0.68;
    10 mm is the largest radius that keeps novelty recall at its goal (0.9). Stereo-like data
    (25 Hz, 4 mm) spread a type over about 20 mm and need a larger radius."""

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
        self._binary: dict[str, SVC] = {}
        self._latent_trajectories: np.ndarray | None = None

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
        late = int(np.floor((1.0 - LATENT_FIT_FRACTION) * (self.config.n_points - 1))) + 1
        frames = np.concatenate([tr[late:] for tr in self._trajectories], axis=0)
        self._pca = PCA(n_components=2, svd_solver="full").fit(frames)
        self._scale = np.maximum(np.sqrt(self._pca.explained_variance_), 1e-9)
        self._latent_trajectories = np.stack([self.latent(tr) for tr in self._trajectories])
        X = np.stack([self._feature_of(tr) for tr in self._trajectories])
        y = np.array(self._labels)
        cfg = self.config
        prims = self.primitives
        self._binary = {}
        if len(prims) > 1:
            for p in prims:
                self._binary[p] = SVC(C=cfg.C, gamma=cfg.gamma / X.shape[1], kernel="rbf",
                                      class_weight="balanced").fit(X, (y == p).astype(int))

    def support_distances(self, G: np.ndarray) -> dict[str, float]:
        """Latent distance (m) of ``G`` to each primitive's nearest stored demonstration."""
        if self._latent_trajectories is None:
            raise RuntimeError("classifier has no demonstrations yet")
        z = self.latent(resample_trajectory(G, self.config.n_points))
        labels = np.array(self._labels)
        return {p: min(latent_distance(z, other) for other in self._latent_trajectories[labels == p])
                for p in self.primitives}

    def decisions(self, G: np.ndarray) -> dict[str, float]:
        """Decision value of every model for ``G``: the binary SVM's, or, while only one
        primitive exists, the support margin ``support_radius`` − distance (m)."""
        if self._latent_trajectories is None:
            raise RuntimeError("classifier has no demonstrations yet")
        if not self._binary:
            return {p: self.config.support_radius - d for p, d in self.support_distances(G).items()}
        f = self.feature(G)[None]
        return {p: float(m.decision_function(f)[0]) for p, m in self._binary.items()}

    def classify(self, G: np.ndarray) -> Classification:
        """Put a segmented, normalised (T, 5, 3) trajectory to every model and fuse."""
        if self._latent_trajectories is None:
            return Classification(primitive_id=None, decisions={})
        dec = self.decisions(G)
        dist = self.support_distances(G)
        reacting = [p for p in dec if dist[p] <= self.config.support_radius
                    and (not self._binary or dec[p] > 0.0)]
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
