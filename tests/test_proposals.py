"""Proposal backends through the config (`build_proposer`), the geometric backend on hard frames,
the proposal-quality table, and the masks and proposal_quality stages on any dataset."""

import hashlib
import json
import os
import re
import subprocess
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.proposals.geometric import working_frame
from binpick.proposals.identity import proposer_identity
from binpick.proposals.quality import best_proposal_per_instance, proposal_quality_tables, summarize
from binpick.proposals.records import decode_mask, make_boxed_record, make_record, upsampled_record, validate_record
from binpick.proposals.runner import build_proposer, propose_dataset
from tests.conftest import PROJECT, composed, stage

H, W = 120, 160


def bricks_frame(rgb_value: int | None = 120, depth: bool = True) -> Frame:
    """A floor 1 m away with two raised blocks (4 cm), each a ground-truth instance."""
    depth_m = np.full((H, W), 1.0, dtype=np.float32)
    rgb = np.full((H, W, 3), 90, dtype=np.uint8)
    masks = []
    for y0, x0 in ((20, 20), (60, 90)):
        mask = np.zeros((H, W), bool)
        mask[y0 : y0 + 30, x0 : x0 + 50] = True
        depth_m[mask] = 0.96
        rgb[mask] = 200
        masks.append(mask)
    if rgb_value is None:
        rgb[:] = 0
    if not depth:
        depth_m[:] = np.nan
    instances = tuple(Instance(i + 1, m, 1.0) for i, m in enumerate(masks))
    return Frame("bricks", rgb, depth_m, Intrinsics(W, H, 200.0, 200.0, W / 2, H / 2), instances)


def geometric():
    config = composed("proposals=geometric").proposals
    return build_proposer(config), config


@pytest.mark.parametrize("box", [(0, 5, 0, 4), (3, 7, 2, 6), (0, 7, 1, 3), (2, 7, 5, 6), (0, 7, 0, 6)])
def test_a_record_made_in_its_box_is_the_record_of_the_whole_mask(box: tuple[int, int, int, int]) -> None:
    top, bottom, left, right = box  # at the first pixel, inside, whole columns, at the last pixel, the image
    rng = np.random.default_rng(right)
    for fraction in (0.3, 0.7, 1.0):
        mask = np.zeros((7, 6), bool)
        mask[top:bottom, left:right] = rng.random((bottom - top, right - left)) < fraction
        mask[top, left] = mask[bottom - 1, right - 1] = True
        whole = make_record(mask, 0.5, 0.25, [[1, 2]], [0, 0, 6, 7], "geometric")
        boxed = make_boxed_record(
            mask[top:bottom, left:right], (top, left), (7, 6), 0.5, 0.25, [[1, 2]], [0, 0, 6, 7], "geometric"
        )
        assert boxed == whole and list(boxed) == list(whole)


def bilinear(mask: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The mask (h, w) interpolated bilinearly at the pixel centres of `size` (H, W), in float64."""
    (h, w), (height, width) = mask.shape, size
    y = np.clip((np.arange(height) + 0.5) * h / height - 0.5, 0, h - 1)
    x = np.clip((np.arange(width) + 0.5) * w / width - 0.5, 0, w - 1)
    y0, x0 = np.minimum(y.astype(int), h - 2), np.minimum(x.astype(int), w - 2)
    fy, fx = (y - y0)[:, None], (x - x0)[None, :]
    m = mask.astype(np.float64)
    top = m[y0][:, x0] * (1 - fx) + m[y0][:, x0 + 1] * fx
    bottom = m[y0 + 1][:, x0] * (1 - fx) + m[y0 + 1][:, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


@pytest.mark.parametrize("size", [(40, 60), (53, 71), (20, 30)])
def test_a_mask_upsampled_in_its_box_is_the_whole_mask_interpolated(size: tuple[int, int]) -> None:
    """Twice, about 2.6 and once the size: the mask is where the bilinear interpolation of the
    whole mask is at least one half (a pixel within the interpolation's 1/32 px rounding of one
    half may go either way), the record's area, box and point follow it."""
    rng = np.random.default_rng(size[1])
    for _ in range(20):
        mask = np.zeros((20, 30), bool)
        top, left = (int(v) for v in rng.integers(0, 15, 2))
        mask[top : top + int(rng.integers(2, 8)), left : left + int(rng.integers(2, 14))] = True
        mask &= rng.random(mask.shape) < 0.8
        mask[top, left] = True
        record = make_record(mask, 0.5, 0.25, [[left, top]], [0, 0, 30, 20], "geometric")
        upsampled = upsampled_record(record, size)
        validate_record(upsampled, size)
        big, value = decode_mask(upsampled), bilinear(mask, size)
        assert not (big != (value >= 0.5))[np.abs(value - 0.5) > 1 / 16].any()
        assert upsampled["area"] == big.sum() and upsampled == make_record(
            big, 0.5, 0.25, upsampled["point_coords"], upsampled["crop_box"], "geometric"
        )
        sx, sy = size[1] / 30, size[0] / 20
        assert upsampled["point_coords"] == [[(left + 0.5) * sx - 0.5, (top + 0.5) * sy - 0.5]]
        assert upsampled["crop_box"] == [0.0, 0.0, float(size[1]), float(size[0])]


def test_a_frame_of_more_pixels_than_the_proposer_works_on_is_resampled() -> None:
    """Colour averaged, depth averaged over the measured pixels of each new pixel (missing where
    fewer than half are measured), the same ray through every pixel centre; a frame of at most
    `max_pixels` is the frame itself."""
    frame = bricks_frame()
    assert working_frame(frame, H * W) is frame
    depth = np.repeat(np.repeat(frame.depth_m, 2, axis=0), 2, axis=1)
    depth[0, 0] = np.nan  # 3 of the 4 pixels measured: their mean
    depth[0, 1] = 1.3
    depth[2:4, 2:4] = np.nan
    depth[2, 2] = 1.0  # 1 of 4: missing
    big_k = Intrinsics(2 * W, 2 * H, 400.0, 400.0, 2 * W / 2, 2 * H / 2)
    big = Frame("big", np.repeat(np.repeat(frame.rgb, 2, axis=0), 2, axis=1), depth, big_k, frame.instances)
    small = working_frame(big, H * W)
    assert small.shape == (H, W) and small.instances is None
    np.testing.assert_array_equal(small.rgb, frame.rgb)
    assert small.depth_m[0, 0] == pytest.approx((1.3 + 1.0 + 1.0) / 3) and np.isnan(small.depth_m[1, 1])
    assert np.allclose(small.depth_m[2:, 2:], frame.depth_m[2:, 2:])
    u, v = np.array([0.5, 7.5, 31.0]), np.array([0.5, 3.5, 20.0])  # pixel centres of the big frame, and beyond
    rays = big_k.backproject(u, v, np.ones(3))
    np.testing.assert_allclose(small.intrinsics.backproject((u + 0.5) / 2 - 0.5, (v + 0.5) / 2 - 0.5, np.ones(3)), rays)


def test_a_frame_twice_the_size_gives_the_frame_s_proposals_upsampled() -> None:
    """The same view at twice the resolution (each pixel four): the proposer works on the
    frame's own pixels, and the masks come back at the frame's size."""
    propose, config = geometric()
    frame = bricks_frame()
    k = frame.intrinsics
    big = Frame(
        "big",
        np.repeat(np.repeat(frame.rgb, 2, axis=0), 2, axis=1),
        np.repeat(np.repeat(frame.depth_m, 2, axis=0), 2, axis=1),
        Intrinsics(2 * W, 2 * H, 2 * k.fx, 2 * k.fy, (k.cx + 0.5) * 2 - 0.5, (k.cy + 0.5) * 2 - 0.5),
        None,
    )
    proposer = build_proposer(replace(config, max_pixels=H * W))
    assert proposer(big) == [upsampled_record(r, big.shape) for r in build_proposer(config)(frame)]


def test_geometric_recovers_isolated_objects_with_valid_records() -> None:
    propose, config = geometric()
    frame = bricks_frame()
    records = propose(frame)
    for record in records:
        validate_record(record, frame.shape)
        assert 0.0 <= record["predicted_iou"] <= 1.0 and 0.0 <= record["stability_score"] <= 1.0
        assert record["backend"] == "geometric"
    best = best_proposal_per_instance(records, frame.instances, None)
    assert [round(b.iou, 2) for b in best] == [1.0, 1.0]
    # A whole object bounded by a depth step has a high boundary quality.
    assert min(records[b.proposal_index]["predicted_iou"] for b in best) > 0.5


@pytest.mark.parametrize(("rgb_value", "depth"), [(None, True), (120, False), (None, False)])
def test_geometric_on_black_image_and_missing_depth(rgb_value, depth) -> None:
    propose, _ = geometric()
    frame = bricks_frame(rgb_value, depth)
    records = propose(frame)
    for record in records:
        validate_record(record, frame.shape)
    if depth or rgb_value is not None:  # depth alone, or colour alone, still separates the blocks
        assert min(b.iou for b in best_proposal_per_instance(records, frame.instances, None)) > 0.9
    else:  # a black image without depth has no edge: one region, the whole image, above max_area_fraction
        assert records == []


def crossed_plate() -> tuple[Frame, np.ndarray, np.ndarray]:
    """A far plate (1.00 m, 4 cm tall) crossed by a nearer bar (0.95 m): the frame (the plate's two
    visible sides one ground-truth object, the bar another), the bar's mask and the visible plate's."""
    depth_m = np.full((H, W), 1.04, dtype=np.float32)
    rgb = np.full((H, W, 3), 90, dtype=np.uint8)
    plate = np.zeros((H, W), bool)
    plate[40:80, 30:130] = True
    bar = np.zeros((H, W), bool)
    bar[20:100, 70:90] = True
    depth_m[plate], rgb[plate] = 1.0, 160
    rgb[plate & (np.arange(W) >= 90)] = 220  # the two sides carry different prints
    depth_m[bar], rgb[bar] = 0.95, 40
    visible = plate & ~bar
    frame = Frame(
        "crossed",
        rgb,
        depth_m,
        Intrinsics(W, H, 200.0, 200.0, W / 2, H / 2),
        (Instance(1, visible, 0.8), Instance(2, bar, 1.0)),
    )
    return frame, bar, visible


def test_an_object_seen_on_both_sides_of_a_nearer_one_is_one_proposal() -> None:
    """The crossed plate's two visible sides are one ground-truth object, and one proposal is their union."""
    frame, bar, visible = crossed_plate()
    depth_m = frame.depth_m
    propose, config = geometric()
    records = propose(frame)
    best = best_proposal_per_instance(records, frame.instances, None)
    assert best[0].iou > 0.98 and best[1].iou > 0.95  # without the union the plate's best is one side, IoU 0.5
    union = records[best[0].proposal_index]
    assert union["predicted_iou"] > 0.5 and union["stability_score"] < 0.9  # no level holds it: the pre-filter drops it
    from binpick.proposals.geometric import occluded_part_pairs, region_graph

    labels = np.where(bar, 2, np.where(visible & (np.arange(W) < 70), 1, np.where(visible, 3, 4))).astype(np.int32)

    def pairs(depth: np.ndarray, max_area_px: float = H * W) -> list[tuple[int, int]]:
        return occluded_part_pairs(region_graph(labels, depth), config.depth_jump_m, 10, max_area_px)

    assert pairs(depth_m) == [(1, 3)]
    apart = np.where(labels == 3, 1.03, depth_m).astype(np.float32)  # the right side 3 cm farther: another object
    assert pairs(apart) == []
    assert pairs(depth_m, 3000) == []  # the union too large
    shadow = (labels == 3) & (np.arange(W) < 100)  # a band of the right side the sensor did not measure
    guessed = np.where(shadow, 0.95, depth_m)  # inpainted from the bar, it would pull the side's mean depth near
    assert pairs(guessed) == []
    assert pairs(np.where(shadow, np.nan, depth_m)) == [(1, 3)]


def test_the_levels_side_by_side_on_threads_give_the_records_of_one_thread() -> None:
    """The proposer runs the edge map's cues and the hierarchy's levels on as many threads as OpenCV
    may use (`on_threads`); on one thread (a worker process with one core) the records are the same,
    the union of the crossed plate's two sides among them."""
    import cv2

    propose, _ = geometric()
    frame, _, _ = crossed_plate()
    threads = cv2.getNumThreads()
    try:
        cv2.setNumThreads(4)
        side_by_side = propose(frame)
        cv2.setNumThreads(1)
        one_thread = propose(frame)
    finally:
        cv2.setNumThreads(threads)
    assert best_proposal_per_instance(side_by_side, frame.instances, None)[0].iou > 0.98
    assert side_by_side == one_thread


def test_a_bowl_seen_from_above_is_one_proposal_and_a_hole_onto_a_flat_surface_is_not_filled() -> None:
    """A bowl on a table (1.00 m) seen from above: a ring-shaped rim (0.90 m) around its farther,
    curved inside (0.92 m at the lip to 0.97 m at the centre), of another colour; one proposal is
    the whole bowl, and stable. A brick whose hole shows a flat surface (another brick's top,
    0.95 m, level or tilted by 1 mm per pixel), or the table (a washer), is not proposed filled:
    the cavity is planar."""
    from binpick.proposals.geometric import cavity_groups, region_graph

    v, u = np.mgrid[0:H, 0:W]
    radius = np.hypot(v - 60, u - 80)
    rim, inside = (radius >= 26) & (radius < 40), radius < 26
    bowl = 0.92 + 0.05 * np.sqrt(np.clip(1 - (radius / 26) ** 2, 0, 1))
    depth_m = np.where(rim, 0.90, np.where(inside, bowl, 1.0)).astype(np.float32)
    rgb = np.full((H, W, 3), 90, dtype=np.uint8)
    rgb[rim], rgb[inside] = 200, 150
    intrinsics = Intrinsics(W, H, 200.0, 200.0, W / 2, H / 2)
    propose, config = geometric()
    frame = Frame("bowl", rgb, depth_m, intrinsics, (Instance(1, rim | inside, 1.0),))
    records = propose(frame)
    whole = best_proposal_per_instance(records, frame.instances, None)[0]
    assert whole.iou > 0.95  # without the union: the rim, IoU 0.58
    # Every level forms the same union, so it is as stable as a region that no threshold moves
    # (as a region's, its stability would be 0.58, its IoU with the rim, below SAM's 0.9 pre-filter).
    assert (
        records[whole.proposal_index]["stability_score"]
        > composed("filter=sam_confidence").filter.stability_score_above
    )
    labels = np.where(rim, 2, np.where(inside, 3, 1)).astype(np.int32)

    def groups(depth: np.ndarray, max_area_px: float = H * W) -> list[tuple[int, ...]]:
        return cavity_groups(region_graph(labels, depth), depth, config.depth_jump_m, 10, max_area_px)

    assert groups(depth_m) == [(3, 2)]  # the table is no cavity
    assert groups(depth_m, 2000) == []  # the union too large
    level = np.full((H, W), 0.95)
    tilted = 1.0 / (1.0 / 0.95 + 0.001 * (u - 80) / 0.95**2)  # a plane: inverse depth affine in the pixel
    for below in (level, tilted, np.ones((H, W))):
        holed = np.where(inside, below, depth_m).astype(np.float32)
        assert groups(holed) == []
        frame = Frame("brick", rgb, holed, intrinsics, (Instance(1, rim | inside, 1.0), Instance(2, rim, 1.0)))
        filled, brick = best_proposal_per_instance(propose(frame), frame.instances, None)
        assert filled.iou < 0.6 and brick.iou > 0.95


def test_a_bowl_seen_obliquely_is_one_proposal_but_a_dome_behind_a_nearer_object_is_not() -> None:
    """A bowl seen obliquely: its inside (an ellipse, the rim tilted away from the camera, the
    inside curving 4 cm farther) meets its nearer front wall (0.92 m) along less than half of its
    outline, so no cavity union forms; the inside lies below its outline and the two are one
    proposal. The same outline around a dome (curving 2 cm towards the camera) is no inside."""
    from binpick.proposals.geometric import below_their_outlines, cavity_groups, front_wall_pairs, region_graph

    v, u = np.mgrid[0:H, 0:W]
    opening, below = ((v - 50) / 22.0) ** 2 + ((u - 80) / 38.0) ** 2, ((v - 64) / 22.0) ** 2 + ((u - 80) / 38.0) ** 2
    inside = opening < 1
    wall = (below < 1) & ~inside & (v > 56)
    rim = 0.95 + 0.0005 * (50 - v)  # the rim's plane, its far side farther
    depth_m = np.where(inside, rim + 0.04 * np.clip(1 - opening, 0, 1), np.where(wall, 0.92, 1.0)).astype(np.float32)
    rgb = np.full((H, W, 3), 90, dtype=np.uint8)
    rgb[inside], rgb[wall] = 150, 200
    frame = Frame(
        "oblique bowl", rgb, depth_m, Intrinsics(W, H, 200.0, 200.0, W / 2, H / 2), (Instance(1, inside | wall, 1.0),)
    )
    propose, config = geometric()
    assert best_proposal_per_instance(propose(frame), frame.instances, None)[0].iou > 0.94  # the inside alone: 0.71
    labels = np.where(inside, 2, np.where(wall, 3, 1)).astype(np.int32)
    graph = region_graph(labels, depth_m)
    p, q, length = graph.adjacency
    assert length[(p == 2) & (q == 3)].sum() < 0.5 * graph.outline[2]
    assert cavity_groups(graph, depth_m, 0.008, 10, H * W) == []
    assert front_wall_pairs(graph, depth_m, 0.008, 10, H * W, set()) == [(2, 3)]
    assert front_wall_pairs(graph, depth_m, 0.008, 10, H * W, {2}) == []  # the inside of a cavity union
    dome = np.where(inside, rim + 0.03 - 0.02 * np.clip(1 - opening, 0, 1), depth_m).astype(np.float32)
    assert below_their_outlines(labels, dome, np.array([2]), 0.008).tolist() == [False]
    assert below_their_outlines(labels, depth_m, np.array([1, 2, 3]), 0.008).tolist() == [False, True, False]
    assert front_wall_pairs(region_graph(labels, dome), dome, 0.008, 10, H * W, set()) == []


def test_a_curved_hollow_among_a_pile_of_nearer_objects_is_no_container() -> None:
    """A curved, farther region (0.95-0.98 m) enclosed on more than half its outline by three nearer
    bars (0.90 m) that reach far past it: every test of a cavity holds but its group's outline is
    not convex, as a container's silhouette is, so it is no cavity union."""
    from binpick.proposals.geometric import CAVITY_MIN_SOLIDITY, cavity_groups, non_planar, region_graph, solidity

    v, u = np.mgrid[0:H, 0:W]
    labels = np.ones((H, W), dtype=np.int32)  # the table
    labels[:, 40:60] = 2  # a bar along the hollow's left side and far beyond it
    labels[20:40, 40:160] = 3  # one along its top, out to the image's right edge
    labels[80:100, 60:80] = 4  # one along part of its bottom
    hollow = (v >= 40) & (v < 80) & (u >= 60) & (u < 100)
    labels[hollow] = 5
    depth_m = np.where(labels == 1, 1.0, 0.90)
    depth_m = np.where(hollow, 0.95 + 0.03 * (1 - ((v - 60) ** 2 + (u - 80) ** 2) / 800.0), depth_m).astype(np.float32)
    graph = region_graph(labels, depth_m)
    assert non_planar(labels, depth_m, np.array([5]), 0.008).tolist() == [True]
    assert solidity(np.isin(labels, [2, 3, 4, 5])) < CAVITY_MIN_SOLIDITY < solidity(hollow)
    assert cavity_groups(graph, depth_m, 0.008, 10, H * W) == []


def test_a_fragment_at_an_object_outline_belongs_to_it_but_a_hole_onto_a_farther_surface_does_not() -> None:
    """An object (0.90 m) on a table (1.00 m), with small regions (fragments, fewer pixels than the
    smallest candidate): one at its outline and at its depth, sharing most of its outline with it,
    joins it; one inside it but 3 cm farther (a surface seen through a hole) stays, as does one that
    shares only half of its outline with the object, and a region as large as a candidate. The level's
    boxes with the fragments joined (`joined_boxes`) are those of its joined labels."""
    from binpick.proposals.geometric import fragment_hosts, joined_boxes, region_boxes, region_graph

    labels = np.ones((H, W), dtype=np.int32)
    labels[30:90, 40:120] = 2
    depth_m = np.where(labels == 2, 0.90, 1.0).astype(np.float32)
    labels[30:36, 60:66] = 3  # at the object's top outline: 6 of its 24 outline pairs face the table
    labels[50:56, 60:66], depth_m[50:56, 60:66] = 4, 0.93  # a hole onto a farther surface
    labels[60:66, 117:123] = 5  # across the object's right outline: half on the table
    labels[70:82, 70:82] = 6  # 144 pixels, as large as the smallest candidate here
    depth_m[labels == 5] = 0.90
    out = fragment_hosts(region_graph(labels, depth_m), 144, depth_m, 0.008)[labels]
    assert (out[30:36, 60:66] == 2).all()
    assert (out[50:56, 60:66] == 4).all() and (out[60:66, 117:123] == 5).all() and (out[70:82, 70:82] == 6).all()
    assert (out[labels != 3] == labels[labels != 3]).all()
    depth_m[np.isin(labels, [3, 4])] = np.nan  # no measured depth: the depth cannot tell, the outline decides
    assert (fragment_hosts(region_graph(labels, depth_m), 144, depth_m, 0.008)[[3, 4]] == 2).all()
    graph = region_graph(labels, depth_m)
    lookup = fragment_hosts(graph, 144, depth_m, 0.008)
    boxes, area = joined_boxes(graph, lookup)  # per label of the cut level, derived without a pass over the image
    expected_boxes, expected_area = region_boxes(lookup[labels])
    n = len(expected_area)
    assert np.array_equal(boxes[:n], expected_boxes) and np.array_equal(area[:n], expected_area)
    assert (area[n:] == 0).all() and area[3] == area[4] == 0 and area[2] == np.isin(labels, [2, 3, 4]).sum()


def test_a_level_at_the_depth_noise_floor_is_left_out_and_every_object_keeps_its_proposal(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Depth noise of 3 mm on 5 mm pixels breaks the floor and the blocks below the lowest threshold
    into noise pieces, many times the next level's components: that level is left out, and each
    block is still found whole. Without the noise every level stays; with the rule switched off,
    the noise level's pieces add proposals and no better mask."""
    from binpick.core.depth import inpaint_missing_depth
    from binpick.proposals import geometric as g

    propose, config = geometric()
    clean = bricks_frame()
    noise = np.random.default_rng(0).normal(0.0, 0.003, (H, W))
    noisy = replace(clean, depth_m=(clean.depth_m + noise).astype(np.float32))
    levels = sorted(config.thresholds)

    def edges_and_seeds(frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        edges = g.edge_map(frame, inpaint_missing_depth(frame.depth_m), config)
        return edges, g.seed_pixels(frame.depth_m, np.isfinite(frame.depth_m), frame.depth_m, config.depth_jump_m)

    def level_components(frame: Frame) -> list[tuple[np.ndarray, np.ndarray]]:
        edges, seeds = edges_and_seeds(frame)
        return [g.interior_components(edges, t, config.min_region_px, seeds) for t in levels]

    noisy_components = level_components(noisy)
    counts = [int((~small).sum()) for _, small in noisy_components[:2]]
    assert counts[0] > g.NOISE_LEVEL_SPLIT * counts[1]
    assert g.levels_above_noise(noisy_components) == 1  # the lowest level left out, the others kept
    assert g.levels_above_noise(level_components(clean)) == 0  # every level kept
    records = propose(noisy)
    best = [b.iou for b in best_proposal_per_instance(records, noisy.instances, None)]
    assert min(best) > 0.99
    monkeypatch.setattr(g, "NOISE_LEVEL_SPLIT", np.inf)
    every_level = propose(noisy)
    assert len(every_level) > len(records)
    assert [b.iou for b in best_proposal_per_instance(every_level, noisy.instances, None)] == best


def lost_face_frame() -> tuple[Frame, np.ndarray, np.ndarray]:
    """`bricks_frame` as a RealSense-like sensor sees dark faces: each block (dark, 0.96 m) has lost
    its depth but for a 10 x 10 px measured patch at its centre, and so has a 16 px ring of the floor
    (1.0 m) around it. The frame, the lost pixels and the blocks' pixels."""
    frame = bricks_frame()
    depth_m, rgb = frame.depth_m.copy(), frame.rgb.copy()
    lost, blocks = np.zeros((H, W), bool), np.zeros((H, W), bool)
    for y0, x0 in ((20, 20), (60, 90)):
        blocks[y0 : y0 + 30, x0 : x0 + 50] = True
        lost[y0 - 16 : y0 + 46, x0 - 16 : x0 + 66] = True
        lost[y0 + 10 : y0 + 20, x0 + 20 : x0 + 30] = False
    rgb[blocks] = 40
    depth_m[lost] = np.nan
    return replace(frame, rgb=rgb, depth_m=depth_m), lost, blocks


def test_a_face_whose_depth_is_lost_keeps_its_own_depth_up_to_its_colour_edge() -> None:
    """Deep inside a hole the colour-guided fill continues the surface of the hole's colour: the
    blocks' lost pixels take the blocks' depth and the floor's the floor's, where Navier-Stokes
    inpainting runs a ramp across both; near measured pixels it is the Navier-Stokes fill, and
    measured pixels keep their depth."""
    import cv2

    from binpick.core.depth import COLOUR_FILL_FROM_PX, COLOUR_FILL_FULL_PX, colour_guided_depth, inpaint_missing_depth

    frame, lost, blocks = lost_face_frame()
    smooth_rgb = cv2.GaussianBlur(frame.rgb, (0, 0), 1.5)
    guided = colour_guided_depth(frame.depth_m, smooth_rgb, 0.008)
    inpainted = inpaint_missing_depth(frame.depth_m)
    distance = cv2.distanceTransform(lost.astype(np.uint8), cv2.DIST_L2, 3)
    deep = lost & (distance >= COLOUR_FILL_FULL_PX)
    # Clear of the colour edge's blurred pixels, which go to either side.
    inside = deep & cv2.erode(blocks.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    outside = deep & ~cv2.dilate(blocks.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert inside.sum() > 100 and outside.sum() > 100
    assert np.abs(guided[inside] - 0.96).max() < 0.002
    assert np.abs(guided[outside] - 1.0).max() < 0.002
    assert np.abs(inpainted[inside] - 0.96).max() > 0.01  # the ramp: the step lands elsewhere
    near = lost & (distance <= COLOUR_FILL_FROM_PX)
    assert np.array_equal(guided[near], inpainted[near])
    assert np.array_equal(guided[~lost], frame.depth_m[~lost])
    assert np.array_equal(colour_guided_depth(bricks_frame().depth_m, smooth_rgb, 0.008), bricks_frame().depth_m)
    assert np.isnan(colour_guided_depth(np.full((H, W), np.nan, np.float32), smooth_rgb, 0.008)).all()


def test_a_map_is_inpainted_once_and_every_caller_gets_its_own_copy(monkeypatch: pytest.MonkeyPatch) -> None:
    """A pick inpaints its frame's depth in the proposer and again in the features: the second
    call is the first's result, not a second inpainting, and writing into one result changes no
    other; another map is inpainted anew."""
    import cv2

    from binpick.core import depth

    calls, inpaint = [], cv2.inpaint
    monkeypatch.setattr(depth.cv2, "inpaint", lambda *args: calls.append(1) or inpaint(*args))
    depth._inpainted.cache_clear()
    frame, _, _ = lost_face_frame()
    first = depth.inpaint_missing_depth(frame.depth_m)
    expected = first.copy()
    first[:] = 0.0  # a caller's own copy
    second = depth.inpaint_missing_depth(frame.depth_m.copy())  # the same values in another array
    assert len(calls) == 1 and np.array_equal(second, expected) and np.isfinite(second).all()
    other = frame.depth_m.copy()
    other[0, 0] = np.nan
    assert not np.array_equal(depth.inpaint_missing_depth(other), np.zeros_like(other)) and len(calls) == 2


def test_the_non_max_suppressions_keep_what_the_greedy_pairwise_comparison_keeps() -> None:
    """The suppressions compare each candidate with all kept ones at once (per level, and by their
    boxes' bound for the unions): on random levels of random regions they keep exactly the
    candidates that comparing every pair in turn keeps."""
    from binpick.proposals import geometric as g

    rng = np.random.default_rng(7)
    for _ in range(20):
        levels = [cv2_labels(rng) for _ in range(3)]
        overlaps = g.level_overlaps(levels)
        areas = [np.bincount(labels.ravel()) for labels in levels]
        candidates = [
            g.Candidate(k, label, int(areas[k][label]), float(rng.random()), 0.0)
            for k in range(3)
            for label in range(1, len(areas[k]))
            if areas[k][label] > 0
        ]
        greedy = []
        for c in sorted(candidates, key=lambda c: -c.predicted_iou):
            if all(
                c.level == o.level
                or overlaps[(c.level, o.level)][c.label, o.label]
                / (c.area + o.area - overlaps[(c.level, o.level)][c.label, o.label])
                <= 0.5
                for o in greedy
            ):
                greedy.append(c)
        assert g.non_max_suppression(candidates, overlaps, 0.5) == greedy

        masks = [labels == label for labels in levels for label in np.unique(labels)[1:]]
        boxed = []
        for mask in masks:
            ys, xs = np.nonzero(mask)
            top, bottom, left, right = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
            boxed.append((mask[top:bottom, left:right], (top, bottom, left, right), int(mask.sum())))
        kept, boxes, counts = [], np.zeros((len(boxed), 4), np.int64), np.zeros(len(boxed), np.int64)
        for b in boxed:
            brute = any(g.window_iou(b, other) > 0.5 for other in kept)
            assert g.near_duplicate(b, kept, boxes[: len(kept)], counts[: len(kept)], 0.5) == brute
            if not brute:
                boxes[len(kept)], counts[len(kept)] = b[1], b[2]
                kept.append(b)
        labels = levels[0]
        members = [1, 3]
        assert np.array_equal(g.member_lookup(int(labels.max()) + 1, members)[labels], np.isin(labels, members))


def cv2_labels(rng: np.random.Generator) -> np.ndarray:
    """(48, 64) int32 labels of a few random overlapping rectangles (0: none), as a level's."""
    labels = np.zeros((48, 64), dtype=np.int32)
    for label in range(1, int(rng.integers(4, 9))):
        top, left = rng.integers(0, 40), rng.integers(0, 56)
        labels[top : top + rng.integers(4, 20), left : left + rng.integers(4, 24)] = label
    return labels


def test_blocks_whose_faces_lost_their_depth_are_found_whole() -> None:
    """On `lost_face_frame` the proposer finds each block to within its outline's pixels (IoU > 0.98):
    the colour-guided fill puts the blocks' depth step at their outline (with the Navier-Stokes fill
    the step lies off it, and the best masks reach 0.94-0.96)."""
    propose, _ = geometric()
    frame, _, _ = lost_face_frame()
    assert min(b.iou for b in best_proposal_per_instance(propose(frame), frame.instances, None)) > 0.98


def test_an_object_with_a_piece_its_edges_cut_off_is_one_proposal() -> None:
    """A block (0.96 m) on a floor (1.0 m) with a knob on its outline 2 cm nearer (0.94 m): depth
    steps cut the knob off at every threshold, a region too small to be a candidate; the block's
    best proposal includes it (without the knob: IoU 0.84)."""
    frame = bricks_frame()
    knob = np.zeros((H, W), bool)
    knob[20:36, 38:54] = True  # on the first block's top outline: 16 of its 64 outline pairs face the floor
    depth_m = frame.depth_m.copy()
    depth_m[knob] = 0.94
    frame = replace(frame, depth_m=depth_m)
    _, config = geometric()
    config = replace(config, min_area_fraction=0.015)  # the smallest candidate 288 pixels, more than the knob's 256
    propose = build_proposer(config)
    assert knob.sum() < config.min_area_fraction * H * W
    block = best_proposal_per_instance(propose(frame), frame.instances, None)[0]
    assert block.iou > 0.98


def test_a_shadow_band_without_measured_depth_joins_the_region_of_its_colour() -> None:
    """A near object (0.5 m, green) on a table (0.6 m, grey) with a table-coloured band of missing
    depth on its left, as a depth sensor's shadow, and a hole inside the object (speckle).
    Filled, the band is a ramp from table to object with no depth edge; as seeds its pixels
    would join the object at the higher thresholds. Not seeds where the ramp lies between the
    two surfaces (measured depths on both of its sides), they join the table, the region of their
    colour (but for the pixels beside the band's pixels whose filled depth is the table's or, right
    beside the object, the object's: these seed, and may take their neighbour to that side); the
    hole inside one surface seeds."""
    import cv2

    from binpick.core.depth import colour_guided_depth
    from binpick.proposals.geometric import COLOR_BLUR_PX, edge_map, interior_components, regions_below, seed_pixels

    config = composed().proposals
    rgb = np.full((60, 64, 3), 120, np.uint8)
    raw = np.full((60, 64), 0.6, np.float32)
    rgb[10:50, 24:52], raw[10:50, 24:52] = (40, 160, 60), 0.5
    raw[10:50, 18:24] = np.nan
    raw[28:31, 36:39] = np.nan  # speckle inside the object, farther than SHADOW_RADIUS_PX from the table
    frame = Frame("shadow", rgb, raw, Intrinsics(64, 60, 50.0, 50.0, 32, 30), None)
    smooth = cv2.GaussianBlur(rgb, (0, 0), COLOR_BLUR_PX)
    depth_m = colour_guided_depth(raw, smooth, config.depth_jump_m)
    edges = edge_map(frame, depth_m, config)
    measured = np.isfinite(raw)
    seeds = seed_pixels(raw, measured, depth_m, config.depth_jump_m)
    band, ramp = seeds[10:50, 18:24], np.abs(depth_m[10:50, 18:24] - 0.55) < 0.05 - config.depth_jump_m
    assert ramp.any() and not band[ramp].any() and band[:, 0].all()  # the ramp; the column that continues the table
    middle = ramp & np.roll(ramp, 1, axis=1) & np.roll(ramp, -1, axis=1)  # the ramp but beside its ends
    assert middle.any()
    assert seeds[28:31, 36:39].all() and seeds[measured].all()
    assert seed_pixels(raw, np.zeros_like(measured), depth_m, config.depth_jump_m).all()  # no depth at all
    joined_as_seeds = []
    for threshold in config.thresholds:
        labels = regions_below(
            interior_components(edges, threshold, config.min_region_px, seeds),
            smooth,
            depth_m,
            measured,
            config.depth_jump_m,
        )
        assert labels[20, 30] != labels[20, 5]
        assert (labels[10:50, 18:24][middle] == labels[20, 5]).all(), threshold
        as_seeds = regions_below(
            interior_components(edges, threshold, config.min_region_px, np.ones_like(measured)),
            smooth,
            depth_m,
            measured,
            config.depth_jump_m,
        )
        joined_as_seeds.append(bool((as_seeds[10:50, 18:24] == as_seeds[20, 30]).any()))
    assert any(joined_as_seeds)


def brick_with_a_hole_and_lost_depth() -> Frame:
    """A brick's top (0.96 m, bright) on the floor (1.0 m), a hole through it onto the floor, and a
    2 px band of the top without depth across it beside the hole (a RealSense-like sensor's
    dropout): the band's pixels see the top and the floor within SHADOW_RADIUS_PX."""
    rgb = np.full((H, W, 3), 90, np.uint8)
    depth = np.full((H, W), 1.0, np.float32)
    top = np.zeros((H, W), bool)
    top[20:60, 20:110] = True
    v, u = np.mgrid[0:H, 0:W]
    hole = (v - 40) ** 2 + (u - 60) ** 2 <= 6**2
    top &= ~hole
    rgb[top], depth[top] = 200, 0.96
    depth[top & (u >= 50) & (u < 52)] = np.nan
    return Frame("holed", rgb, depth, Intrinsics(W, H, 200.0, 200.0, W / 2, H / 2), (Instance(1, top, 1.0),))


def test_a_face_that_lost_its_depth_beside_a_hole_is_found_whole() -> None:
    """The band's filled depth continues the top beside it (within BESIDE_RADIUS_PX), so its pixels
    seed and the top is one region; were they no seeds (the floor seen through the hole and the
    top both within SHADOW_RADIUS_PX), the band would cut the top in two at every level."""
    propose, _ = geometric()
    frame = brick_with_a_hole_and_lost_depth()
    best = best_proposal_per_instance(propose(frame), frame.instances, None)[0]
    assert best.iou > 0.95


def test_an_edge_band_pixel_with_measured_depth_joins_the_region_at_its_depth() -> None:
    """Two regions, near (0.50 m, x < 10) and far (0.60 m), with a 4-px edge band between them that
    the colour watershed gave to the near one. A band pixel that measured the far depth moves to
    the far region; one with the same (inpainted) depth but no measurement stays, as does one at
    the near depth."""
    from binpick.core.depth import inpaint_missing_depth
    from binpick.proposals.geometric import depth_band_relabel

    raw = np.where(np.arange(20) < 10, 0.5, 0.6).astype(np.float32)[None, :].repeat(20, axis=0)
    raw[12, 10] = 0.5
    raw[5, 10] = np.nan  # no measurement: inpainted from its neighbours
    depth_m = inpaint_missing_depth(raw)
    depth_m[5, 10] = 0.6  # even where the inpainted depth matches the far side
    frame = Frame("band", np.full((20, 20, 3), 90, np.uint8), raw, Intrinsics(20, 20, 20.0, 20.0, 10, 10), None)
    measured = np.isfinite(frame.depth_m) & (frame.depth_m > 0)
    labels = np.where(np.arange(20) < 12, 1, 2).astype(np.int32)[None, :].repeat(20, axis=0)
    interior = np.ones((20, 20), bool)
    interior[:, 8:12] = False  # the edge band, labelled 1
    moved = depth_band_relabel(labels, interior, depth_m, measured, 0.008)
    assert moved[10, 10] == 2 and (moved[:, 11] == 2).all()  # measured at the far depth
    assert moved[5, 10] == 1 and moved[12, 10] == 1  # no measured depth; measured at the near depth
    assert (moved[:, :10] == 1).all() and (moved[:, 12:] == 2).all()
    assert depth_band_relabel(labels, interior, depth_m, np.zeros((20, 20), bool), 0.008) is labels


def test_proposal_quality_table_from_the_cache(tmp_path: Path) -> None:
    frame = bricks_frame()
    propose, config = geometric()
    propose_dataset([frame.frame_id], lambda _: frame, propose, proposer_identity(config), tmp_path)
    instances, frames = proposal_quality_tables([frame.frame_id], lambda _: frame, proposer_identity(config), tmp_path)
    assert list(instances["instance_id"]) == [1, 2] and instances["iou"].min() > 0.99
    summary = summarize(instances, frames)
    assert summary["visible_0.5"]["mean_best_iou"] > 0.99 and summary["proposals_per_frame"]["min"] >= 2
    other = proposer_identity(replace(config, nms_iou=0.5))
    with pytest.raises(DatasetError, match="run the masks stage"):
        proposal_quality_tables([frame.frame_id], lambda _: frame, other, tmp_path)


@pytest.mark.stage
def test_masks_and_quality_stages_take_any_dataset(tiny_sileane: Path, tmp_path: Path) -> None:
    overrides = ["dataset=sileane", f"dataset.root={tiny_sileane}"]
    for name in ("masks", "proposal_quality"):
        result = stage(name, *overrides, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "data/proposals/sileane/geometric").iterdir()) == [
        "brick_0_000.json",
        "brick_0_001.json",
    ]
    summary = json.loads((tmp_path / "reports/sileane/proposal_quality_geometric.json").read_text())
    assert summary["frames"] == 2 and summary["instances"] == 4
    rerun = subprocess.run(
        [sys.executable, str(PROJECT / "stages" / "masks.py"), *overrides],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert "0 computed, 2 reused" in rerun.stdout


def test_proposer_identity_covers_config_and_code(monkeypatch: pytest.MonkeyPatch) -> None:
    """A change of the configuration or of any source file the backend runs changes its identity."""
    geometric_config, sam_config = composed().proposals, composed("proposals=sam").proposals
    identity, sam_identity = proposer_identity(geometric_config), proposer_identity(sam_config)
    assert identity["config"] == asdict(geometric_config)
    assert proposer_identity(replace(geometric_config, nms_iou=0.5)) != identity
    real_read = Path.read_bytes
    for edited, changes_geometric, changes_sam in (
        ("core/depth.py", True, True),
        ("proposals/records.py", True, True),
        ("core/rle.py", True, True),
        ("core/frame.py", True, True),
        ("proposals/geometric.py", True, False),
        ("proposals/sam.py", False, True),
        ("core/config.py", False, False),  # its values are hashed
        ("core/paths.py", False, False),
    ):  # only config.py imports it
        monkeypatch.setattr(
            Path,
            "read_bytes",
            lambda self, e=edited: real_read(self) + (b"# edited" if self.as_posix().endswith(f"binpick/{e}") else b""),
        )
        assert (proposer_identity(geometric_config) != identity) == changes_geometric, edited
        assert (proposer_identity(sam_config) != sam_identity) == changes_sam, edited


def test_a_new_checkpoint_at_the_same_path_is_a_new_proposer(tmp_path: Path) -> None:
    checkpoint = tmp_path / "sam_vit_b_01ec64.pth"
    config = replace(composed("proposals=sam").proposals, checkpoint=str(checkpoint))
    absent = proposer_identity(config)
    assert "checkpoint_sha256" not in absent  # nothing to hash: loading it fails with its own error
    checkpoint.write_bytes(b"weights one")
    first = proposer_identity(config)
    checkpoint.write_bytes(b"weights two")
    os.utime(checkpoint, ns=(1, 1))  # a new modification time, however coarse the file system's clock
    second = proposer_identity(config)
    assert first["checkpoint_sha256"] == hashlib.sha256(b"weights one").hexdigest()
    assert second["checkpoint_sha256"] == hashlib.sha256(b"weights two").hexdigest()
    assert first["config"] == second["config"] and first["code_sha256"] == second["code_sha256"]


def test_a_mask_decoded_in_a_window_is_the_decoded_mask_cut_to_it() -> None:
    """`decode_window` reads the compressed counts back (`rle_counts`) and expands only the
    window's columns: the same pixels as pycocotools' whole decode, for random and boxed
    masks, long runs (multi-character and delta-coded counts) and empty windows."""
    from pycocotools import mask as mask_utils

    from binpick.core.rle import decode_window, encode_mask, rle_counts

    rng = np.random.default_rng(0)
    for case in range(200):
        h, w = (int(v) for v in rng.integers(1, 90, 2))
        mask = rng.random((h, w)) < rng.random()
        if case % 2:
            mask = np.zeros((h, w), bool)
            top, left = rng.integers(0, h), rng.integers(0, w)
            mask[top : rng.integers(top, h + 1), left : rng.integers(left, w + 1)] = True
        rle = encode_mask(mask)
        assert rle_counts(rle).sum() == h * w
        rows, columns = (slice(*sorted(int(v) for v in rng.integers(0, n + 1, 2))) for n in (h, w))
        window = decode_window(rle, rows, columns)
        assert window.dtype == np.uint8 and window.flags.c_contiguous
        np.testing.assert_array_equal(window, mask_utils.decode(rle)[rows, columns], err_msg=f"case {case}")


@pytest.mark.parametrize(
    ("points", "problem"),
    [
        ([[float("nan"), 2.0]], "point_coords lie outside the 7x6 frame or are not finite"),
        ([[8.5, 2.0]], "point_coords lie outside the 7x6 frame"),
        ([[-1.0, 2.0]], "point_coords lie outside the 7x6 frame"),
        ([[1.0]], "point_coords is not a list of [x, y] numbers"),
        ("1, 2", "point_coords is not a list of [x, y] numbers"),
        ([["1", 2]], "point_coords is not a list of [x, y] numbers"),
    ],
)
def test_a_record_whose_points_are_not_in_its_frame_is_refused(points: object, problem: str) -> None:
    mask = np.zeros((6, 7), dtype=bool)
    mask[1:3, 2:5] = True
    record = make_record(mask, 0.5, 0.25, [[1, 2]], [0, 0, 7, 6], "geometric")
    validate_record(record, (6, 7))
    validate_record({**record, "point_coords": []}, (6, 7))  # a mask without a seed point
    with pytest.raises(ValueError, match=re.escape(problem)):
        validate_record({**record, "point_coords": points}, (6, 7))
