"""Random sequential placement of the rock feed (numpy only)."""
import sys

import numpy as np
import pytest

from conftest import SCENES

sys.path.insert(0, str(SCENES))
import rock_feed  # noqa: E402


def one_at_a_time(inside, lo, hi, radii, rng, tries, others_c, others_r):
    """The placement as first written: each try drawn and checked on its own."""
    placed, keep = [], []
    for k, r in enumerate(radii):
        for _ in range(tries):
            c = rng.uniform(lo + r, hi - r)
            if (inside(c, r) and not np.any(np.linalg.norm(others_c - c, axis=1) < r + others_r)
                    and all(np.linalg.norm(c - q) >= r + rq for q, rq in placed)):
                placed.append((c, r))
                keep.append(k)
                break
    return np.array([c for c, _ in placed]).reshape(-1, 3), keep


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_drawing_the_tries_together_places_what_one_at_a_time_did_and_leaves_the_seed_where_it_was(seed):
    lo, hi = np.zeros(3), np.array([0.2, 0.1, 0.15])
    inside = lambda c, r: np.hypot(c[0] - 0.1, c[1] - 0.05) < 0.08 - r  # noqa: E731  a cylinder in the box
    setup = np.random.default_rng(100 + seed)
    others_c, others_r = setup.uniform(lo, hi, (60, 3)), setup.uniform(0.005, 0.015, 60)  # rocks already there
    radii = setup.uniform(0.008, 0.02, 80)  # more than fit
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    got, kept = rock_feed.random_positions(inside, lo, hi, radii, a, 25, (others_c, others_r))
    want, wanted = one_at_a_time(inside, lo, hi, radii, b, 25, others_c, others_r)
    assert 5 < len(kept) < len(radii) and kept == wanted
    np.testing.assert_array_equal(got, want)
    assert a.uniform() == b.uniform()  # the generator goes on as it would have
    # nothing placed overlaps an obstacle or another placed ball, and all lie in the region
    gap = np.linalg.norm(got[:, None] - others_c[None], axis=2) - radii[kept][:, None] - others_r[None]
    assert gap.min() >= 0 and all(inside(c, r) for c, r in zip(got, radii[kept]))


def test_without_obstacles_or_room_nothing_or_everything_is_placed():
    rng = np.random.default_rng(3)
    centres, kept = rock_feed.random_positions(lambda c, r: False, [0, 0, 0], [1, 1, 1], [0.1] * 4, rng)
    assert centres.shape == (0, 3) and kept == []
    centres, kept = rock_feed.random_positions(lambda c, r: True, [0, 0, 0], [1, 1, 1], [0.01] * 4, rng)
    assert kept == [0, 1, 2, 3] and centres.shape == (4, 3)
