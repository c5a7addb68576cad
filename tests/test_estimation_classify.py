"""Grasp-type classification (§7.4.1): latent space, one model per primitive, novelty, state."""

import json

import numpy as np
import pytest

from grasp.classify import (GRIP_RADIUS_M, ClassifierConfig, GraspClassifier, grip_normalised,
                            chosen_grid_point, interpolation_distances, merge_parameters,
                            resample_trajectory, select_config)


RELAXED_HAND = np.array([[0.03, 0.04, 0.06], [0.06, 0.02, 0.10], [0.06, 0.0, 0.11],
                         [0.055, -0.02, 0.10], [0.05, -0.04, 0.09]])
"""Fingertips (m, hand frame) of a relaxed open hand, thumb first."""


def _grip(kind: int) -> np.ndarray:
    """The closed fingertip layout of grasp ``kind`` (m, hand frame; RMS radius about 30 mm):
    a shape of its own around a grip centre in front of the palm."""
    return np.array([0.07, 0.0, 0.06]) + np.random.default_rng(100 + kind).normal(0.0, 0.018, (5, 3))


def _family(kind: int, rng: np.random.Generator, n: int = 40, variation: float = 0.15) -> np.ndarray:
    """A synthetic closing movement: fingertips move from a relaxed open hand to the layout of
    ``kind``; between demonstrations the grip is scaled about its centre (relative spread
    ``variation``, as object and hand sizes differ) and shifted by a few mm."""
    start = RELAXED_HAND + rng.normal(0, 0.001, (5, 3))
    grip = _grip(kind)
    centre = grip.mean(axis=0)
    end = centre + rng.normal(0, 0.002, 3) + rng.uniform(1.0 - variation, 1.0 + variation) * (grip - centre)
    s = np.linspace(0, 1, n)[:, None, None]
    return start + (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5) * (end - start) + \
        rng.normal(0, 0.0005, (n, 5, 3))


@pytest.fixture
def trained():
    rng = np.random.default_rng(0)
    clf = GraspClassifier()
    for kind in range(3):
        for _ in range(10):
            clf.add(f"type{kind}", _family(kind, rng), refit=False)
    clf.fit()
    return clf, rng


def test_known_types_are_recognised_and_new_ones_flagged(trained):
    clf, rng = trained
    hits = [clf.classify(_family(kind, rng)).primitive_id == f"type{kind}"
            for kind in range(3) for _ in range(5)]
    assert np.mean(hits) >= 0.9
    novel = clf.classify(_family(7, rng))
    assert novel.is_new and novel.reacting == []


def test_grip_normalisation_removes_the_grip_size_and_keeps_its_shape():
    """The same grasp around a larger object (the closing fingertips scaled about the grip) has
    the same grip-normalised configuration; another grasp's layout does not."""
    grip = _grip(0)
    centre = grip.mean(axis=0)
    shape = grip_normalised(grip.ravel())
    radius = np.sqrt(((shape.reshape(5, 3)) ** 2).sum(axis=1).mean())
    assert radius == pytest.approx(GRIP_RADIUS_M)
    np.testing.assert_allclose(grip_normalised((centre + 1.4 * (grip - centre)).ravel()), shape, atol=1e-12)
    np.testing.assert_allclose(grip_normalised((grip + [0.01, -0.02, 0.005]).ravel()), shape, atol=1e-12)
    assert np.sqrt(((grip_normalised(_grip(1).ravel()) - shape) ** 2).sum() / 5) > 0.3 * GRIP_RADIUS_M
    with pytest.raises(ValueError, match="extent"):
        grip_normalised(np.tile([0.05, 0.0, 0.1], 5))


def test_grasps_of_one_type_around_small_and_large_objects_are_one_primitive():
    """Trained on grips around objects of one size only, the classifier recognises the same
    types around objects 40 % larger (scaled grips) and still flags a new type."""
    rng = np.random.default_rng(8)
    clf = GraspClassifier()
    for kind in range(4):
        for _ in range(8):
            clf.add(f"type{kind}", _family(kind, rng, variation=0.02), refit=False)
    clf.fit()

    def larger(kind: int) -> np.ndarray:
        G = _family(kind, rng, variation=0.02)
        centre = G[-1].mean(axis=0)
        s = np.linspace(0.0, 1.0, len(G))[:, None, None] ** 3
        return G + 0.4 * s * (G[-1] - centre)  # the closing ends on a 40 % wider grip

    assert all(clf.classify(larger(kind)).primitive_id == f"type{kind}" for kind in range(4) for _ in range(3))
    assert clf.classify(larger(6)).is_new


def test_single_primitive_uses_a_one_class_model():
    rng = np.random.default_rng(1)
    clf = GraspClassifier()
    for _ in range(10):
        clf.add("only", _family(0, rng), refit=False)
    clf.fit()
    assert np.mean([clf.classify(_family(0, rng)).primitive_id == "only" for _ in range(10)]) >= 0.8
    assert clf.classify(_family(2, rng)).is_new


def test_state_round_trip_gives_identical_decisions(trained):
    clf, rng = trained
    state = json.loads(json.dumps(clf.to_dict()))
    back = GraspClassifier.from_dict(state)
    for kind in (0, 1, 2, 5):
        G = _family(kind, rng)
        a, b = clf.classify(G), back.classify(G)
        assert a.primitive_id == b.primitive_id
        assert a.decisions == pytest.approx(b.decisions, abs=1e-9)


def test_bad_state_and_input_raise():
    with pytest.raises(ValueError, match="version"):
        GraspClassifier.from_dict({"version": 99})
    with pytest.raises(ValueError):
        resample_trajectory(np.zeros((10, 4, 3)))
    with pytest.raises(ValueError):
        resample_trajectory(np.full((10, 5, 3), np.nan))
    assert GraspClassifier().classify(np.zeros((10, 5, 3))).is_new


def test_update_is_mean_of_stored_and_new():
    np.testing.assert_allclose(merge_parameters([1.0, 3.0], [3.0, 5.0]), [2.0, 4.0])
    with pytest.raises(ValueError):
        merge_parameters([1.0], [1.0, 2.0])


@pytest.mark.parametrize("n_demos", [1, 2])
def test_few_demonstrations_per_primitive_are_recognised(n_demos):
    """The learner's online regime: each primitive has one or two demonstrations. A further
    demonstration of a known grasp updates it; one of a grasp never shown is new. The
    variation between demonstrations of a type (5 % of the closing movement, a few mm)
    is that of the mocap-like benchmark data, below the support radius."""
    rng = np.random.default_rng(3)
    kinds = (0, 2, 4)
    for known in (kinds[:1], kinds):  # one primitive (one-class) and several (binary SVMs)
        clf = GraspClassifier()
        for kind in known:
            for _ in range(n_demos):
                clf.add(f"type{kind}", _family(kind, rng, variation=0.05), refit=False)
        clf.fit()
        hits = [clf.classify(_family(kind, rng, variation=0.05)).primitive_id == f"type{kind}"
                for kind in known for _ in range(10)]
        assert np.mean(hits) >= 0.9
        assert all(clf.classify(_family(kind, rng, variation=0.05)).is_new for kind in (1, 3, 6) for _ in range(3))


def test_support_follows_the_spread_of_the_demonstrations():
    """Noisier demonstrations of the same types (as from stereo tracking) get a wider support."""
    radii = []
    for noise in (0.0005, 0.004):
        rng = np.random.default_rng(4)
        clf = GraspClassifier()
        for kind in range(3):
            for _ in range(6):
                G = _family(kind, rng, variation=0.05)
                clf.add(f"type{kind}", G + rng.normal(0.0, noise, G.shape), refit=False)
        clf.fit()
        radii.append(clf.support_radius)
    assert radii[1] > 2.0 * radii[0]
    single = GraspClassifier()
    single.add("one", _family(0, np.random.default_rng(5)))
    assert single.spread == single.config.spread_prior



def test_interpolation_distance_measures_to_the_segments_between_demonstrations():
    """A query between two demonstrations lies on their segment (distance 0 there, where the
    nearest demonstration alone is half the gap away); beyond the ends the distance is to the end
    point; off the segment it is the perpendicular distance; one demonstration is a point."""
    demos = np.array([[0.0, 0.0], [0.02, 0.0]])
    queries = np.array([[0.01, 0.0], [0.03, 0.0], [0.01, 0.004], [-0.003, -0.004]])
    assert interpolation_distances(queries, demos) == pytest.approx([0.0, 0.01, 0.004, 0.005])
    assert interpolation_distances(queries[:1], demos[:1]) == pytest.approx([0.01])
    duplicate = np.array([[0.0, 0.0], [0.0, 0.0]])
    assert interpolation_distances(queries[:1], duplicate) == pytest.approx([0.01])


def test_one_wide_early_pair_does_not_set_the_support_alone():
    """An online library's first pair that happens to be two different grasps (90 mm apart)
    widens the spread only to the prior's weight (the learner's ``spread_prior_weight``); ten
    such pairs do set it, and without the weight the one pair does."""
    config = ClassifierConfig(spread_prior_weight=4)

    def spread(pairs: int, cfg: ClassifierConfig) -> tuple[float, float]:
        rng = np.random.default_rng(7)
        clf = GraspClassifier(cfg)
        for k in range(pairs):
            clf.add(f"merged{k}", _family(0, rng, variation=0.0), refit=False)
            clf.add(f"merged{k}", _family(3, rng, variation=0.0), refit=False)
        clf.add("other", _family(1, rng), refit=False)
        clf.fit()
        return clf.spread, float(np.linalg.norm(clf._support_features[0] - clf._support_features[1]))

    prior = config.spread_prior
    one, pair = spread(1, config)
    assert pair > 3.0 * prior
    assert one == pytest.approx(prior)  # median of 2 wide distances and 4 × the prior
    assert spread(10, config)[0] > 3.0 * prior
    assert spread(1, ClassifierConfig())[0] == pytest.approx(pair)

def test_a_library_of_one_demonstration_sees_a_grasp_its_latent_space_does_not_span():
    """The PCA of one stored demonstration spans only its own closing movement: a grasp whose
    pinkie ends 30 mm elsewhere projects onto nearly the same latent trajectory (14 mm from it
    before the supports measured the configurations themselves, inside the 20 mm support). With
    the back-projection error counted it lies 35 mm away and is a new grasp; the same grasp
    again is still recognised."""
    rng = np.random.default_rng(0)
    end = _grip(0)

    def closing(final: np.ndarray, n: int = 40) -> np.ndarray:
        s = np.linspace(0, 1, n)[:, None, None]
        return RELAXED_HAND + (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5) * (final - RELAXED_HAND) + \
            rng.normal(0, 0.0005, (n, 5, 3))

    clf = GraspClassifier(ClassifierConfig(spread_prior_weight=4))
    clf.add("first", closing(end))
    other = end.copy()
    other[4] += [0.03, 0.0, 0.0]
    latent_distance = float(np.linalg.norm(clf.feature(closing(other)) - clf.feature(closing(end))))
    assert latent_distance < clf.support_radius
    assert clf.support_distances(closing(other))["first"] > 1.5 * clf.support_radius
    assert clf.classify(closing(other)).is_new
    assert clf.classify(closing(end)).primitive_id == "first"


def test_select_config_cross_validates_on_training_data():
    rng = np.random.default_rng(6)
    trajectories = [_family(kind, rng, variation=0.05) for kind in range(5) for _ in range(4)]
    labels = [f"type{kind}" for kind in range(5) for _ in range(4)]
    grid = {"n_components": (2, 3), "support_factor": (0.01, 2.0)}
    selection = select_config(trajectories, labels, grid=grid, n_folds=2, n_novel_groups=2)
    assert len(selection.scores) == 4
    # a support 100× tighter than the spread flags every held-out demonstration as new
    tight = [s for s in selection.scores if s["support_factor"] == 0.01]
    assert all(s["accuracy"] == 0.0 and s["novelty_recall"] == 1.0 for s in tight)
    assert selection.config.support_factor == 2.0
    best = max(s["score"] for s in selection.scores)
    assert best >= 0.8
    with pytest.raises(ValueError):
        select_config(trajectories[:4], labels[:4], grid=grid)


def test_the_chosen_grid_point_is_the_most_accurate_that_clears_the_novelty_floor():
    """Novelty recall is a bar, accuracy the aim: of the points at or above the floor the most
    accurate wins even where a point below it has the better mean; with the floor out of reach
    of every point the best mean wins; ties go to the earlier point."""
    def point(accuracy: float, novelty: float) -> dict:
        return {"accuracy": accuracy, "novelty_recall": novelty, "score": 0.5 * (accuracy + novelty)}

    scores = [point(0.80, 0.99), point(0.90, 0.92), point(0.97, 0.85), point(0.90, 0.95)]
    assert chosen_grid_point(scores, novelty_floor=0.9) == 1
    assert chosen_grid_point(scores, novelty_floor=0.8) == 2
    assert chosen_grid_point(scores, novelty_floor=0.99) == 0
    assert chosen_grid_point(scores, novelty_floor=1.0) == 3


def test_select_config_scores_each_support_factor_as_its_own_fit_would():
    """One fit per fold scores every support factor: the same figures as a grid point fitted on
    its own."""
    rng = np.random.default_rng(7)
    trajectories = [_family(kind, rng, variation=0.1) for kind in range(4) for _ in range(4)]
    labels = [f"type{kind}" for kind in range(4) for _ in range(4)]
    shared = select_config(trajectories, labels, grid={"support_factor": (1.0, 1.75)}, n_folds=2,
                           n_novel_groups=2)
    for point in shared.scores:
        alone = select_config(trajectories, labels, grid={"support_factor": (point["support_factor"],)},
                              n_folds=2, n_novel_groups=2)
        assert alone.scores[0] == point
