"""Grasp-type classification of demonstrations (thesis §7.4.1, after Do et al. 2009 and
Fischer et al. 2011).

Fingertip configurations (15-D: five in-hand fingertips, normalised to the reference hand),
grip-normalised (:func:`grip_normalised`: relative to the fingertips' centroid and scaled to a
common grip radius, so that the size of the grasped object relative to the hand drops out and
the shape of the grip stays), are projected onto a low-dimensional latent space found by PCA
over the stored demonstrations (§4.1.1; fitted on their enclosing phase, :data:`LATENT_FIT_FRACTION`). The
thesis uses two principal components; ``ClassifierConfig.n_components`` is a meta parameter
(§4.1.1 reports 5–7 mm back-projection error with two components and about 4 mm with three).

A demonstration becomes a fixed-length feature (:meth:`GraspClassifier.feature`): its
latent trajectory from Tstart to Tend, time-normalised and resampled at
:data:`N_FEATURE_POINTS` fixed phases s ∈ [0, 1], each phase weighted by
w(s) ∝ s^``weight_power`` (every demonstration starts from a relaxed open hand; the grasp
type shows as the fingers enclose the object), each point scaled by √w(s), so that the
feature's Euclidean distance is the w-weighted RMS distance of the latent points (metres).

Per known primitive one binary ``sklearn.svm.SVC`` (RBF) is trained with that primitive's
demonstrations as positives and all others as negatives. A binary SVM alone also reacts far
away from all training data, which would hide new grasp types; so every primitive also has a
one-class model, its *support*: a demonstration lies in it when its distance to the
primitive's demonstrations and the segments between them (:func:`interpolation_distances`) is
at most ``support_factor`` × the *spread*. That distance is
taken between the configuration trajectories themselves (grip-normalised, at the same phases
and weights, 15-D per phase: :meth:`GraspClassifier.configuration_feature`), i.e. the latent
distance together with the back-projection error of §4.1.1 (how far a configuration lies from
the latent space): a PCA fitted on the few demonstrations an online library starts with spans
only their own closing movements and would project a new grasp type's differences away
(fitted on one demonstration's enclosing phase it has three dimensions). The spread is the median
distance of a stored demonstration, left out, to the other demonstrations of its own primitive
(pooled over the primitives with two or more, ``spread_prior`` counted
``spread_prior_weight`` times among those distances; ``spread_prior`` while none has). The spread
follows the data: stereo-tracked demonstrations (several mm of noise) scatter more than
mocap ones and get a wider support, and a primitive seen only twice gets a wider one than a
primitive seen ten times. The RBF width is tied to it too (γ = 1 / (2 (``kernel_width`` ×
spread)²)). A model *reacts* when the demonstration lies in its support and, while there are
two or more primitives, its binary decision value is positive; while only one primitive
exists, the support is its model. The decisions are fused by taking the reacting model with
the largest decision value; if no model reacts, the demonstration shows a new grasp (§7.4.1:
"if no model reacts, a new grasp primitive is created").

The meta parameters (latent dimension, phase weighting, C, kernel width, support factor) are
chosen by cross-validation on training demonstrations only (:func:`select_config`).

The classifier state (stored features, labels, meta parameters) serialises to plain JSON
(:meth:`GraspClassifier.to_dict`); models are refitted deterministically on load.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np
import sklearn
from sklearn.decomposition import PCA
from sklearn.svm import SVC

N_FEATURE_POINTS = 16
"""Phases at which the latent trajectory is sampled in the fixed-length feature."""
GRIP_RADIUS_M = 0.04
"""Common grip radius (m) every fingertip configuration is rescaled to before the PCA
(:func:`grip_normalised`): about the RMS fingertip radius of the reference hand's relaxed and
power-grasp configurations (30–50 mm), so that feature distances keep the scale of fingertip
distances."""
STATE_VERSION = 3
LATENT_FIT_FRACTION = 0.25
"""The PCA is fitted on the configurations of the last quarter of normalised time of every
stored demonstration (the enclosing hand, where the grasp types differ; all start from a
relaxed open hand)."""


def phase_weights(n_points: int, power: float) -> np.ndarray:
    """Weights w(s) ∝ s^power of the feature's phases s = 0 … 1, summing to one."""
    if n_points < 2 or not np.isfinite(power) or power < 0:
        raise ValueError(f"need n_points >= 2 and power >= 0, got {n_points}, {power}")
    w = np.linspace(0.0, 1.0, n_points) ** power
    return w / w.sum()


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


def grip_normalised(configurations: np.ndarray) -> np.ndarray:
    """(..., 15) fingertip configurations → the same configurations relative to their
    fingertips' centroid and scaled to the RMS radius :data:`GRIP_RADIUS_M` (m).

    The shape of the grip without its size: demonstrations of one type differ mostly in the
    size of the grasped object relative to the hand (0.75–1.25 object scale over 0.85–1.15 hand
    scale after §7.3.2), which scales the closing fingertips about the grip; the type is the
    shape. A configuration whose fingertips all coincide raises."""
    c = np.asarray(configurations, dtype=float)
    G = c.reshape(c.shape[:-1] + (5, 3))
    centred = G - G.mean(axis=-2, keepdims=True)
    rms = np.sqrt((centred ** 2).sum(axis=-1).mean(axis=-1))[..., None, None]
    if not (rms > 1e-6).all():
        raise ValueError("fingertip configuration without extent (all fingertips within 1 µm)")
    return (centred * (GRIP_RADIUS_M / rms)).reshape(c.shape)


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
    """Meta parameters. The defaults are what :func:`select_config` chose on the training
    demonstrations of the classification benchmark (bench/classification.py, seed 0, mocap-like)
    while the supports measured latent distances, except ``spread_prior`` and
    ``spread_prior_weight``, which only the learner's regime uses. With the supports on the
    configurations and the segments between demonstrations (:func:`interpolation_distances`),
    chosen above the novelty floor (:data:`NOVELTY_FLOOR`), the benchmark's own selection is again
    6 components and support factor 2.0 on seed 0 (2.5 with kernel width 4 on seed 1; the grid and
    every score are in bench/results/classification.json; the benchmark evaluates with what it
    selects); the online learner keeps 6 and 2.0: replaying its protocol offline (the
    bench.learner plan and noise of seeds 0–5, the real detector and Knowledge, second-round
    own-type updates as bench.learner counts them) gave 0.65 with 6 / 2.0, 0.59 with 3 / 2.0 and
    0.57 with 3 / 1.75."""

    n_points: int = N_FEATURE_POINTS
    n_components: int = 6
    """Latent dimensions (principal components); 2 in the thesis. On the benchmark's training
    data (seed 0) the best cross-validated score with 2 / 3 / 4 / 6 components was
    0.81 / 0.84 / 0.90 / 0.92 (mean of accuracy and novelty recall; before grip normalisation
    0.78 / 0.84 / 0.89 / 0.90), with the supports on the configurations 0.89 / 0.92 / 0.90 / 0.91."""
    weight_power: float = 12.0
    """Phase weighting w(s) ∝ s^weight_power of the feature (12: the last third of the
    enclosing movement carries nearly all the weight)."""
    C: float = 10.0
    """SVC soft-margin constant."""
    kernel_width: float = 2.0
    """RBF width in units of the spread."""
    support_factor: float = 2.0
    """Support radius in units of the spread."""
    spread_prior: float = 0.010
    """Spread (m) while no primitive has two demonstrations (the learner's first
    demonstrations, stereo-tracked). Chosen by replaying the learner's protocol offline (24 + 24
    unlabelled demonstrations, two per type and round, classify then store; the bench.learner
    plan with seeds 10 / 11 / 12, i.e. demonstration seeds 10001+, not the learner benchmark's;
    generated stereo demonstrations, 25 Hz, 4 mm, prepared as the learner does with the
    estimated hand length) with the other defaults and ``spread_prior_weight`` 4:
    0.005 / 0.0075 / 0.010 / 0.0125 / 0.015 / 0.020 m gave second-round own-type updates of
    0.56 / 0.64 / 0.68 / 0.57 / 0.54 / 0.33 (mean of the three plans; before grip normalisation
    the prior was 0.020 m and gave 0.53 on the same plans). Rechecked with the supports on the
    configurations (the replay of the bench.learner plans with seeds 0–5, see above): 0.0075 /
    0.010 / 0.0125 m gave 0.62 / 0.65 / 0.58, and support factors 1.75 / 2.0 / 2.5 with 0.010 m
    0.58 / 0.65 / 0.58."""
    spread_prior_weight: int = 0
    """How many nearest-own-demonstration distances the prior counts as in the spread's median
    (:func:`_pooled_spread`). 0 (the benchmark's regime, ten demonstrations per primitive,
    mocap-like): the data alone. The online learner, whose library grows from one or two
    demonstrations per primitive, uses 4 (``services.learner.knowledge.CLASSIFIER_CONFIG``),
    so that its first pairs do not set the support alone (in the replay of ``spread_prior``,
    0 / 4 / 8 gave 0.56 / 0.68 / 0.69 with the 0.010 m prior). Before grip normalisation, 4 here
    moved seed 0's selection to 4 latent dimensions and its held-out accuracy from 0.875 to
    0.825 (the stereo-sized prior was above most mocap-like distances)."""

    def to_dict(self) -> dict:
        return dict(vars(self))


class GraspClassifier:
    """Multi-model SVM classifier over stored demonstrations (one model per primitive)."""

    def __init__(self, config: ClassifierConfig | None = None) -> None:
        self.config = config or ClassifierConfig()
        self._trajectories: list[np.ndarray] = []
        self._labels: list[str] = []
        self._pca: PCA | None = None
        self._binary: dict[str, SVC] = {}
        self._features: np.ndarray | None = None
        self._support_features: np.ndarray | None = None
        self._spread = self.config.spread_prior

    @property
    def primitives(self) -> list[str]:
        return sorted(set(self._labels))

    @property
    def n_demonstrations(self) -> int:
        return len(self._labels)

    @property
    def spread(self) -> float:
        """Median distance (m, support features, :func:`interpolation_distances`) of a stored
        demonstration to its primitive's other ones."""
        return self._spread

    @property
    def support_radius(self) -> float:
        return self.config.support_factor * self._spread

    def add(self, primitive_id: str, G: np.ndarray, refit: bool = True) -> None:
        """Store a segmented, normalised (T, 5, 3) in-hand fingertip trajectory as a
        demonstration of ``primitive_id`` and retrain."""
        self._store(primitive_id, resample_trajectory(G, self.config.n_points))
        if refit:
            self.fit()

    def _store(self, primitive_id: str, configurations: np.ndarray) -> None:
        if not isinstance(primitive_id, str) or not primitive_id:
            raise ValueError("primitive_id must be a non-empty string")
        self._trajectories.append(configurations)
        self._labels.append(primitive_id)

    def latent(self, configurations: np.ndarray) -> np.ndarray:
        """Project (..., 15) fingertip configurations, grip-normalised (:func:`grip_normalised`),
        onto the latent space (..., d)."""
        if self._pca is None:
            raise RuntimeError("classifier has no demonstrations yet")
        c = grip_normalised(configurations)
        d = self._pca.n_components_
        return self._pca.transform(c.reshape(-1, 15)).reshape(c.shape[:-1] + (d,))

    def feature(self, G: np.ndarray) -> np.ndarray:
        """Fixed-length feature of a (T, 5, 3) trajectory: its latent trajectory at the fixed
        phases, each point scaled by the square root of its phase weight (flattened, m)."""
        return self._features_of([resample_trajectory(G, self.config.n_points)])[0]

    def configuration_feature(self, G: np.ndarray) -> np.ndarray:
        """The supports' feature of a (T, 5, 3) trajectory: its grip-normalised configurations
        (:func:`grip_normalised`) at the fixed phases, each scaled by the square root of its
        phase weight (flattened, n_points · 15, m). Its distances are the latent feature's plus
        the back-projection error (§4.1.1) of the configurations outside the latent space."""
        return self._configuration_features_of([resample_trajectory(G, self.config.n_points)])[0]

    def _features_of(self, configs: list[np.ndarray]) -> np.ndarray:
        """(n, n_points · d) features of n resampled (n_points, 15) trajectories (one projection)."""
        w = phase_weights(self.config.n_points, self.config.weight_power)
        return (self.latent(np.stack(configs)) * np.sqrt(w)[:, None]).reshape(len(configs), -1)

    def _configuration_features_of(self, configs: list[np.ndarray]) -> np.ndarray:
        """(n, n_points · 15) support features of n resampled (n_points, 15) trajectories."""
        w = phase_weights(self.config.n_points, self.config.weight_power)
        return (grip_normalised(np.stack(configs)) * np.sqrt(w)[:, None]).reshape(len(configs), -1)

    def fit(self) -> None:
        """(Re)fit the PCA latent space, the spread and one model per primitive."""
        if not self._labels:
            raise RuntimeError("classifier has no demonstrations yet")
        cfg = self.config
        late = int(np.floor((1.0 - LATENT_FIT_FRACTION) * (cfg.n_points - 1))) + 1
        frames = np.concatenate([tr[late:] for tr in self._trajectories], axis=0)
        n_components = min(cfg.n_components, len(frames), 15)
        self._pca = PCA(n_components=n_components, svd_solver="full").fit(grip_normalised(frames))
        X = self._features_of(self._trajectories)
        y = np.array(self._labels)
        self._features = X
        self._support_features = self._configuration_features_of(self._trajectories)
        self._spread = _pooled_spread(self._support_features, y, cfg.spread_prior, cfg.spread_prior_weight)
        self._binary = {}
        prims = self.primitives
        if len(prims) > 1:
            gamma = 1.0 / (2.0 * (cfg.kernel_width * self._spread) ** 2)
            for p in prims:
                self._binary[p] = SVC(C=cfg.C, gamma=gamma, kernel="rbf",
                                      class_weight="balanced").fit(X, (y == p).astype(int))

    def _support_distances_of(self, configs: list[np.ndarray]) -> dict[str, np.ndarray]:
        """(n,) distances (m) of n resampled (n_points, 15) trajectories' support features to
        each primitive's demonstrations (:func:`interpolation_distances`)."""
        F = self._configuration_features_of(configs)
        labels = np.array(self._labels)
        return {p: interpolation_distances(F, self._support_features[labels == p]) for p in self.primitives}

    def support_distances(self, G: np.ndarray) -> dict[str, float]:
        """Distance (m) of ``G``'s support feature (:meth:`configuration_feature`) to each
        primitive's stored demonstrations (:func:`interpolation_distances`)."""
        if self._features is None:
            raise RuntimeError("classifier has no demonstrations yet")
        configs = [resample_trajectory(G, self.config.n_points)]
        return {p: float(d[0]) for p, d in self._support_distances_of(configs).items()}

    def decisions(self, G: np.ndarray) -> dict[str, float]:
        """Decision value of every model for ``G``: the binary SVM's, or, while only one
        primitive exists, the support margin (support radius − distance, m)."""
        if self._features is None:
            raise RuntimeError("classifier has no demonstrations yet")
        dec, _ = self._decide([resample_trajectory(G, self.config.n_points)])
        return {p: float(v[0]) for p, v in dec.items()}

    def _decide(self, configs: list[np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Decision values and support distances of resampled (n_points, 15) trajectories."""
        dist = self._support_distances_of(configs)
        if not self._binary:
            return {p: self.support_radius - d for p, d in dist.items()}, dist
        F = self._features_of(configs)
        return {p: m.decision_function(F) for p, m in self._binary.items()}, dist

    def classify(self, G: np.ndarray) -> Classification:
        """Put a segmented, normalised (T, 5, 3) trajectory to every model and fuse."""
        if self._features is None:
            return Classification(primitive_id=None, decisions={})
        return self._classify_configurations([resample_trajectory(G, self.config.n_points)])[0][0]

    def _classify_configurations(self, configs: list[np.ndarray],
                                 support_radii: tuple[float, ...] | None = None) -> list[list[Classification]]:
        """Classify resampled (n_points, 15) configurations, once per support radius (m;
        default: the configured one). :func:`select_config` scores every support factor on
        one fit and one set of decisions."""
        dec, dist = self._decide(configs)
        radii = (self.support_radius,) if support_radii is None else support_radii
        out = []
        for radius in radii:
            results = []
            for i in range(len(configs)):
                d = {p: float(v[i]) for p, v in dec.items()}
                reacting = [p for p in d if dist[p][i] <= radius and (not self._binary or d[p] > 0.0)]
                best = max(reacting, key=lambda p: d[p]) if reacting else None
                results.append(Classification(primitive_id=best, decisions=d, reacting=sorted(reacting)))
            out.append(results)
        return out

    def to_dict(self) -> dict:
        """Plain-JSON state: stored resampled trajectories, labels and meta parameters."""
        return {"version": STATE_VERSION, "config": self.config.to_dict(),
                "labels": list(self._labels),
                "trajectories": [tr.tolist() for tr in self._trajectories]}

    @classmethod
    def from_dict(cls, data: dict) -> GraspClassifier:
        """Rebuild from :meth:`to_dict` output (refits the models deterministically)."""
        if not isinstance(data, dict) or data.get("version") != STATE_VERSION:
            version = data.get("version") if isinstance(data, dict) else None
            raise ValueError(f"unsupported classifier state (version {version!r}, "
                             f"expected {STATE_VERSION})")
        clf = cls(ClassifierConfig(**data["config"]))
        labels, trajs = data["labels"], data["trajectories"]
        if len(labels) != len(trajs):
            raise ValueError("classifier state: labels and trajectories differ in length")
        for label, tr in zip(labels, trajs):
            arr = np.asarray(tr, dtype=float)
            if arr.shape != (clf.config.n_points, 15) or not np.isfinite(arr).all():
                raise ValueError(f"classifier state: bad trajectory of shape {arr.shape}")
            clf._store(str(label), arr)
        if clf._labels:
            clf.fit()
        return clf


def interpolation_distances(queries: np.ndarray, demonstrations: np.ndarray) -> np.ndarray:
    """Distance (m) of each of the (n, d) ``queries`` to the nearest point of the polyline
    family spanned by the (m, d) ``demonstrations`` of one primitive: the segments between every
    pair of them (and the points themselves, m = 1).

    A primitive's demonstrations differ mostly along continuous factors (the object's size
    against the hand, the hand's size, the pace); a demonstration lying between two of them (an
    object size in between) belongs to the primitive as much as one next to either. On the
    classification benchmark (seeds 0 and 1, ten demonstrations per type) the segments moved the
    accuracy at the same novelty recall up by 0.03–0.05 over the nearest demonstration alone."""
    Q = np.asarray(queries, dtype=float)
    O = np.asarray(demonstrations, dtype=float)
    best = np.linalg.norm(Q[:, None] - O[None], axis=2).min(axis=1)
    i, j = np.triu_indices(len(O), k=1)
    a, ab = O[i], O[j] - O[i]
    length2 = np.einsum("kd,kd->k", ab, ab)
    keep = length2 > 1e-18
    if not keep.any():
        return best
    a, ab, length2 = a[keep], ab[keep], length2[keep]
    t = np.clip((Q @ ab.T - np.einsum("kd,kd->k", a, ab)) / length2, 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    return np.minimum(best, np.linalg.norm(Q[:, None] - foot, axis=2).min(axis=1))


def _pooled_spread(X: np.ndarray, y: np.ndarray, prior: float, prior_weight: int) -> float:
    """Median distance (:func:`interpolation_distances`) of a demonstration to the other ones of
    its primitive, left out in turn, over the primitives with two or more demonstrations, with
    ``prior`` counted ``prior_weight`` times among those distances; ``prior`` if there are none."""
    nearest = []
    for p in np.unique(y):
        own = X[y == p]
        if len(own) < 2:
            continue
        nearest.extend(interpolation_distances(own[k:k + 1], np.delete(own, k, axis=0))[0]
                       for k in range(len(own)))
    return float(np.median(nearest + [prior] * prior_weight)) if nearest else float(prior)


@dataclass
class Selection:
    """Outcome of :func:`select_config`."""

    config: ClassifierConfig
    scores: list[dict]
    """Every grid point with its cross-validated accuracy, novelty recall and score."""


DEFAULT_GRID: dict[str, tuple] = {
    "n_components": (2, 3, 4, 6),
    "weight_power": (1.0, 4.0, 12.0),
    "C": (10.0,),
    "kernel_width": (2.0, 4.0, 8.0),
    "support_factor": (1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0),
}
"""The grid :func:`select_config` searches by default (252 points)."""
NOVELTY_FLOOR = 0.9
"""Cross-validated novelty recall a configuration must reach to be chosen for its accuracy
(:func:`select_config`; the classification benchmark's goal). On the benchmark (seeds 0 and 1)
choosing the most accurate configuration above it instead of the best mean of accuracy and
novelty recall moved the held-out accuracy from 0.875 / 0.821 to 0.887 / 0.879 with novelty
recall 0.967 / 0.954."""


def select_config(trajectories: list[np.ndarray], labels: list[str], *,
                  grid: dict[str, tuple] | None = None, base: ClassifierConfig | None = None,
                  n_folds: int = 5, n_novel_groups: int = 3, seed: int = 0,
                  novelty_floor: float = NOVELTY_FLOOR) -> Selection:
    """Meta parameters by cross-validation on training demonstrations only.

    For every grid point: *accuracy*, the share of demonstrations assigned to their own
    primitive by a classifier trained on the other folds (stratified ``n_folds``-fold); *novelty
    recall*, with the primitives split into ``n_novel_groups`` groups and each group left out of
    training in turn, the share of its demonstrations flagged as new; the *score* is their mean
    (the balanced accuracy of "known and right" against "new"). Of the grid points whose novelty
    recall reaches ``novelty_floor`` the most accurate wins (novelty recall is a bar to clear,
    accuracy the aim); if none reaches it, the best score wins. Ties go to the earlier point in
    grid order (the grid lists the thesis's values first; the support factor counts as the last
    key: it only enters the fusion, so one fit per fold scores all its values).

    Args:
        trajectories: (T, 5, 3) segmented, normalised in-hand fingertip trajectories.
        labels: their primitives (at least ``n_novel_groups`` + 1 distinct, two or more
            demonstrations each).
    """
    base = base or ClassifierConfig()
    grid = DEFAULT_GRID if grid is None else grid
    configs = [resample_trajectory(G, base.n_points) for G in trajectories]
    y = np.array(labels)
    prims = sorted(set(labels))
    if len(prims) <= n_novel_groups or min(np.sum(y == p) for p in prims) < 2:
        raise ValueError("select_config needs more primitives than novelty groups and two or "
                         "more demonstrations of each")
    rng = np.random.default_rng(seed)
    fold = np.empty(len(y), dtype=int)
    for p in prims:
        idx = np.flatnonzero(y == p)
        fold[idx] = rng.permutation(np.arange(len(idx)) % n_folds)
    groups = [prims[g::n_novel_groups] for g in range(n_novel_groups)]
    fitted = [k for k in grid if k != "support_factor"]
    factors = grid.get("support_factor", (base.support_factor,))
    scores = []
    # inputs are checked by resample_trajectory; sklearn's per-call checks cost a third of the time
    with sklearn.config_context(assume_finite=True):
        for values in itertools.product(*(grid[k] for k in fitted)):
            cfg = replace(base, **dict(zip(fitted, values)))
            for factor, (accuracy, novelty) in zip(factors, _cross_validated(cfg, configs, y, fold, groups,
                                                                             factors)):
                scores.append({**dict(zip(fitted, values)), "support_factor": factor, "accuracy": accuracy,
                               "novelty_recall": novelty, "score": 0.5 * (accuracy + novelty)})
    best = chosen_grid_point(scores, novelty_floor)
    chosen = {k: scores[best][k] for k in (*fitted, "support_factor")}
    return Selection(config=replace(base, **chosen), scores=scores)


def chosen_grid_point(scores: list[dict], novelty_floor: float = NOVELTY_FLOOR) -> int:
    """Index of the grid point :func:`select_config` chooses from its ``scores`` (each with
    ``accuracy``, ``novelty_recall`` and ``score``): the most accurate of those whose novelty
    recall reaches ``novelty_floor``, else the best score; ties to the earlier point."""
    clearing = [i for i, s in enumerate(scores) if s["novelty_recall"] >= novelty_floor]
    if clearing:
        return max(clearing, key=lambda i: (scores[i]["accuracy"], -i))
    return max(range(len(scores)), key=lambda i: (scores[i]["score"], -i))


def _cross_validated(config: ClassifierConfig, configs: list[np.ndarray], y: np.ndarray, fold: np.ndarray,
                     groups: list[list[str]], factors: tuple[float, ...]) -> list[tuple[float, float]]:
    """(accuracy, novelty recall) of ``config`` for each support factor (:func:`select_config`);
    the factor only enters the fusion, so one fit per fold serves all of them."""
    right = np.zeros(len(factors))
    for k in range(int(fold.max()) + 1):
        clf = _trained(config, [c for c, f in zip(configs, fold) if f != k], y[fold != k])
        held = np.flatnonzero(fold == k)
        radii = tuple(factor * clf.spread for factor in factors)
        for j, results in enumerate(clf._classify_configurations([configs[i] for i in held], radii)):
            right[j] += sum(r.primitive_id == y[i] for r, i in zip(results, held))
    flagged, total = np.zeros(len(factors)), 0
    for novel in groups:
        keep = ~np.isin(y, novel)
        clf = _trained(config, [c for c, m in zip(configs, keep) if m], y[keep])
        left_out = [c for c, m in zip(configs, keep) if not m]
        radii = tuple(factor * clf.spread for factor in factors)
        for j, results in enumerate(clf._classify_configurations(left_out, radii)):
            flagged[j] += sum(r.is_new for r in results)
        total += len(left_out)
    return [(float(r / len(y)), float(f / total)) for r, f in zip(right, flagged)]


def _trained(config: ClassifierConfig, configs: list[np.ndarray], labels: np.ndarray) -> GraspClassifier:
    clf = GraspClassifier(config)
    for c, p in zip(configs, labels):
        clf._store(str(p), c)
    clf.fit()
    return clf


def merge_parameters(stored: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Update of a primitive (§7.4.1): the mean of the stored and the new parameter set."""
    stored, new = np.asarray(stored, dtype=float), np.asarray(new, dtype=float)
    if stored.shape != new.shape:
        raise ValueError(f"parameter sets differ in shape: {stored.shape} vs {new.shape}")
    return 0.5 * (stored + new)
