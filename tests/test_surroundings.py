"""The occlusion and separation terms on hand-built depth maps: a brick on top, a brick under
another, a brick beside another, a part of one surface, depth holes at the edges, and the
terms as features of every proposal."""

import numpy as np
import pytest

from binpick.scoring.features import frame_features
from binpick.scoring.surroundings import (
    RING_PX,
    SEPARATION_NORMALISER_M,
    depth_or_zero,
    occlusion_margin_m,
    occlusion_score,
    outline_depth_steps,
    separation_score,
)
from tests.test_features import H, W, box, make_frame, record

FLOOR_M, BRICK_M = 1.0, 0.035  # depth of the floor; a brick's height


def scores(mask: np.ndarray, depth_m: np.ndarray) -> tuple[float, float]:
    """(occlusion, separation) of a (H, W) bool mask on a (H, W) depth map (the whole image as its window)."""
    steps, references = outline_depth_steps(mask.astype(np.uint8), depth_or_zero(depth_m))
    return occlusion_score(steps, references), separation_score(steps)


def floor() -> np.ndarray:
    return np.full((H, W), FLOOR_M, dtype=np.float32)


def test_a_brick_lying_free_on_top_is_neither_occluded_nor_flush() -> None:
    depth = floor()
    brick = box(20, 40, 25, 55)
    depth[brick] = FLOOR_M - BRICK_M
    assert scores(brick, depth) == pytest.approx((0.0, 0.0), abs=1e-5)


def test_a_brick_under_another_is_occluded_where_the_other_lies() -> None:
    depth = floor()
    depth[box(20, 40, 10, 50)] = FLOOR_M - BRICK_M  # the lower brick
    top = box(15, 45, 40, 70)
    depth[top] = FLOOR_M - 2 * BRICK_M  # lies across the lower brick's right end
    visible = box(20, 40, 10, 50) & ~top
    occlusion, separation = scores(visible, depth)
    steps, _ = outline_depth_steps(visible.astype(np.uint8), depth_or_zero(depth))
    assert occlusion == pytest.approx(np.mean(steps < -0.03))  # the ring pixels on the top brick
    assert 0.15 < occlusion < 0.5
    assert separation == pytest.approx(1 - np.mean(steps > 0))  # floor: full separation; top brick: none
    top_occlusion, top_separation = scores(top, depth)
    assert (top_occlusion, top_separation) == pytest.approx((0.0, 0.0), abs=1e-5)


def test_a_brick_beside_another_at_the_same_height_is_flush_where_they_touch() -> None:
    depth = floor()
    left, right = box(20, 40, 10, 40), box(20, 40, 40, 70)
    depth[left | right] = FLOOR_M - BRICK_M
    occlusion, separation = scores(left, depth)
    assert occlusion == 0.0
    steps, _ = outline_depth_steps(left.astype(np.uint8), depth_or_zero(depth))
    shared = np.mean(np.abs(steps) < 1e-6)  # the ring pixels on the neighbour
    assert 0.1 < shared < 0.5 and separation == pytest.approx(shared)
    depth_free = floor()
    depth_free[left] = FLOOR_M - BRICK_M
    assert scores(left, depth_free)[1] < separation  # the same brick alone stands out more


def test_a_part_of_a_surface_does_not_stand_out() -> None:
    depth = floor()
    depth[box(5, 55, 5, 75)] = FLOOR_M - BRICK_M
    assert scores(box(20, 40, 25, 55), depth) == pytest.approx((0.0, 1.0), abs=1e-5)


def test_the_separation_step_is_scaled_by_two_centimetres_and_clipped() -> None:
    depth = floor()
    brick = box(20, 40, 25, 55)
    depth[brick] = FLOOR_M - SEPARATION_NORMALISER_M / 4
    assert scores(brick, depth)[1] == pytest.approx(0.75, abs=1e-5)


def test_depth_holes_at_the_edges_are_left_out_and_the_margin_grows_with_depth() -> None:
    depth = floor()
    brick = box(20, 40, 25, 55)
    depth[brick] = FLOOR_M - BRICK_M
    grown = np.zeros_like(brick)
    grown[17:43, 22:58] = True
    depth[grown & ~brick] = np.nan  # a 3-pixel band without depth around the brick, inside the ring's reach
    assert 3 < RING_PX
    assert scores(brick, depth) == pytest.approx((0.0, 0.0), abs=1e-5)
    depth[brick] = np.nan  # nothing inside: no reference for any ring pixel
    assert scores(brick, depth) == pytest.approx((0.0, 1.0), abs=1e-5)
    assert occlusion_margin_m(np.array([0.5, 1.0, 2.0])) == pytest.approx([0.002, 0.0045, 0.018])
    near = floor()
    near[brick] = FLOOR_M - BRICK_M
    near[box(20, 40, 55, 65)] = FLOOR_M - BRICK_M - 0.004  # 4 mm nearer: within the 4.5 mm margin at 1 m
    assert scores(brick, near)[0] == 0.0


def test_the_terms_are_features_of_every_proposal_on_their_crops() -> None:
    depth = floor()
    depth[box(20, 40, 10, 50)] = FLOOR_M - BRICK_M
    top = box(15, 45, 40, 70)
    depth[top] = FLOOR_M - 2 * BRICK_M
    masks = [top, box(20, 40, 10, 50) & ~top, box(0, 10, 0, 10)]  # the last touches the image corner
    rows, _ = frame_features(make_frame(depth), [record(m) for m in masks], np.nan)
    for mask, (_, row) in zip(masks, rows.iterrows()):
        assert (row["occlusion_score"], row["separation_score"]) == pytest.approx(scores(mask, depth))
    assert rows["occlusion_score"].iloc[1] > 0.15 and rows["occlusion_score"].iloc[0] == 0.0
