"""Fusing drawer estimates from many views: DBSCAN on handle positions, sign-consistent axis averaging."""

import numpy as np
import pytest

from perception.drawers import DrawerEstimate, DrawerPerceptionError, fuse_detections
from perception.geometry import unit


def estimate(position, axis=(0.0, -1.0, 0.0), confidence=0.5, width=0.6, height=0.25):
    return DrawerEstimate(np.asarray(position, float), np.asarray(axis, float), width, height, confidence)


def test_views_of_two_drawers_fuse_into_two_estimates():
    rng = np.random.default_rng(0)
    top, bottom = np.array([0.0, -0.05, 0.8]), np.array([0.0, -0.05, 0.5])
    views = [estimate(top + rng.normal(0, 0.01, 3)) for _ in range(3)]
    views += [estimate(bottom + rng.normal(0, 0.01, 3), confidence=0.4) for _ in range(2)]
    fused = fuse_detections(views)
    assert [f.views for f in fused] == [3, 2]
    np.testing.assert_allclose(fused[0].handle_position, np.mean([v.handle_position for v in views[:3]], axis=0))
    np.testing.assert_allclose(fused[1].handle_position, np.mean([v.handle_position for v in views[3:]], axis=0))
    assert fused[0].confidence == pytest.approx(1 - 0.5**3)
    assert fused[1].confidence == pytest.approx(1 - 0.6**2)


def test_positions_and_sizes_are_confidence_weighted():
    fused = fuse_detections([estimate((0.0, 0.0, 0.5), confidence=0.9, width=0.6),
                             estimate((0.0, 0.0, 0.58), confidence=0.1, width=0.4)])
    assert len(fused) == 1
    np.testing.assert_allclose(fused[0].handle_position, [0.0, 0.0, 0.508])
    assert fused[0].width == pytest.approx(0.58)


def test_axes_are_flipped_to_agree_before_averaging():
    tilt = 0.1
    axes = [(tilt, -1.0, 0.0), (-tilt, -1.0, 0.0), (-tilt, 1.0, 0.0)]  # the last points into the cabinet
    fused = fuse_detections([estimate((0.0, 0.0, 0.5), axis=a, confidence=c) for a, c in zip(axes, (0.9, 0.5, 0.5))])
    assert len(fused) == 1
    flipped = [unit(np.array(axes[0])), unit(np.array(axes[1])), -unit(np.array(axes[2]))]
    expected = unit(0.9 * flipped[0] + 0.5 * flipped[1] + 0.5 * flipped[2])
    np.testing.assert_allclose(fused[0].axis, expected, atol=1e-9)
    assert fused[0].axis[1] < -0.99


def test_eps_decides_what_is_one_drawer():
    pair = [estimate((0.0, 0.0, 0.5)), estimate((0.0, 0.0, 0.58))]
    assert len(fuse_detections(pair, eps=0.1)) == 1
    assert len(fuse_detections(pair, eps=0.05)) == 2


def test_clusters_chain_through_neighbours_as_dbscan_does():
    chain = [estimate((0.0, 0.0, z)) for z in (0.5, 0.58, 0.66)]  # ends 16 cm apart, links 8 cm
    assert [f.views for f in fuse_detections(chain, eps=0.1)] == [3]


def test_result_is_sorted_most_confident_first():
    fused = fuse_detections([estimate((0.0, 0.0, 0.5), confidence=0.2), estimate((1.0, 0.0, 0.5), confidence=0.7)])
    assert [round(f.confidence, 3) for f in fused] == [0.7, 0.2]


def test_no_estimates_fuse_to_nothing_and_eps_must_be_positive():
    assert fuse_detections([]) == []
    with pytest.raises(DrawerPerceptionError, match="eps"):
        fuse_detections([estimate((0.0, 0.0, 0.5))], eps=0.0)


def test_drawers_pulled_sideways_or_off_their_cabinet_are_not_plausible():
    from perception.drawers.fusion import plausible_drawers

    cabinet = np.array([[-0.4, 0.0, 0.0], [0.4, 0.5, 1.0]])  # its box: the front at y = 0, pulled towards -y
    fronts = [estimate((x, -0.03, z), confidence=0.8) for x, z in ((-0.2, 0.3), (0.2, 0.3), (0.0, 0.7))]
    side_panel = estimate((0.42, 0.2, 0.5), axis=(1.0, 0.0, 0.0), confidence=0.9)  # a side seen as a front
    above = estimate((0.0, -0.03, 1.6), confidence=0.9)  # nothing of the cabinet is there
    assert plausible_drawers([*fronts, side_panel, above], [cabinet]) == [True, True, True, False, False]
    assert plausible_drawers([side_panel, above], []) == [True, True]  # no cabinet known: all may be drawers
