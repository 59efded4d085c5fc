"""The weight-free `geometric` proposer: a segmentation hierarchy over RGB-D discontinuities.

Its pixel values (`*_px`, the radii below) were chosen on 640x480 frames, and its cost grows with
the pixels. A frame of more than `max_pixels` pixels (twice 640x480 in conf/proposals/) is
proposed resampled to about that many at its aspect ratio (`working_frame`: colour averaged over
each new pixel's area, depth over its measured pixels), and the masks are resampled back
(`binpick.proposals.records.upsampled_record`), as SAM proposes at its fixed input size: a
1280x960 frame, proposed at 905x679, costs about twice a 640x480 one, not four times.

Per frame:
1. An edge map `E` (H, W) in [0, 1], the largest of three cues:
   - depth discontinuities: the part of the depth step across a pixel that the surface
     slopes on either side do not explain, divided by `depth_jump_m`. A steep but
     continuous surface (a brick's side face seen at a grazing angle, whose depth changes
     by several millimetres per pixel) is explained by its own slope and is no
     discontinuity; an occlusion step, with a surface on either side that does not run
     into the other, is one;
   - creases: the angle between surface normals a few pixels apart, divided by
     `crease_angle_deg`; a convex crease (a ridge towards the camera, such as a brick's
     top-to-side edge) counts `convex_crease_weight` of a concave one (a valley, such as
     where a brick meets the floor or another brick), since objects are convex;
   - colour edges: the Sobel gradient of the blurred image divided by `color_contrast`,
     times `color_edge_weight`.
   Missing depth is filled first (`binpick.core.depth.colour_guided_depth`): near measured
   pixels by Navier-Stokes inpainting, deep inside wide holes (a face a RealSense-like sensor
   lost whole) from the measured surface whose colour floods it; then the map is smoothed by
   a bilateral filter (steps above `depth_jump_m` stay sharp).
2. A hierarchy: for each threshold `t` in `thresholds`, the regions are the 4-connected
   components of `E < t` of at least `min_region_px` among the seed pixels: those with
   measured depth, and those whose missing depth lies inside one surface, or whose filled depth
   is the surface behind them or continues the one right beside them (`seed_pixels`: an
   inpainted shadow band between an object and the table is a ramp with no depth edge, which
   would join the two), and every remaining pixel joins one
   by a marker watershed on the (lightly blurred) colour image; the watershed's one-pixel
   lines join their most similar-coloured neighbouring region. Last, where colour and
   measured depth disagree, depth decides (`depth_band_relabel`): an edge-band pixel whose
   depth the sensor measured (not inpainted) and that lies more than `depth_jump_m` from
   every interior pixel of its region within `BAND_RADIUS_PX`, but at the depth of another
   region's interior there, joins that region (the colour watershed puts a silhouette 2-3 px
   inside the band beside a step on dark or low-contrast objects). Low
   thresholds give object parts (faces, the floor seen through a hole), high ones whole
   objects and merges of touching objects, walls and floor. A threshold near the edge map's
   noise floor (depth noise on flat faces, large against the normals' few pixels with a
   farther camera or a longer lens) splits the surfaces into hundreds of noise-sized pieces:
   from the lowest threshold up, a level whose components outnumber the next level's more
   than `NOISE_LEVEL_SPLIT` times is left out (`levels_above_noise`).
3. Fragments: a region smaller than the smallest candidate (`min_area_fraction` of the image)
   is no proposal of its own, but on real depth and colour strong edges cut such pieces out of
   an object's outline (the tip of a pot's handle, the strip where a tin lying on its side
   meets the table), and every proposal of the object then lacks them. A fragment that
   shares more than `ENCLOSED_FRACTION` of its outline with one larger region belongs to it
   (`fragment_hosts`), unless it lies farther than that region's measured pixels beside it
   by more than `depth_jump_m`: then it is a surface seen through a small hole. Every region
   of every level, fragments included, whose area lies within the configured fractions of
   the image is a candidate; near-duplicates (mask IoU above `nms_iou`, common between
   neighbouring levels) are dropped greedily in order of `predicted_iou`. The unions below
   are found among the regions as the thresholds cut them (a fragment beside the nearer
   object, joined with one part of an occluded object, would make the two parts touch) and
   take their fragments into their masks.
4. Occluded parts: an object seen on both sides of a nearer one is two regions of every
   level. Per level, two regions that do not touch, both touch a region whose mean depth
   is nearer than theirs by more than `depth_jump_m`, and whose own mean depths differ by
   at most `depth_jump_m`, are one more candidate, their union (`occluded_part_pairs`; mean
   depths of the measured pixels, as the inpainted depth of a shadow band is a guess), its
   `predicted_iou` the union's boundary quality, its `stability_score` as for any region: the
   IoU with the region of the next threshold (`stability_scores`' choice of level) that holds
   most of it. A level holds both parts in one region only together with the object in
   front, so a union is mostly unstable
   and the pre-filter keeps it from the scoring (unless the object in front is small); it
   counts where every proposal does (proposal quality, the runs without the pre-filter).
   Near-duplicate unions (IoU above `nms_iou`) are dropped, the first kept; colour is not
   asked to agree, since the two sides of a box often carry different prints.
5. Cavities: a concave object (cup, bowl, pot) seen from above is two regions, its inside
   and its rim (with the outer wall), split by the rim's real depth step. The inside is the
   one surface that its rim encloses in the image: a container's opening is a closed curve,
   the rim, and the camera sees the inside through it, so the inside's outline runs along the
   rim, which is nearer (the inside lies below the rim's plane); an object on a table is the
   opposite, enclosed by a farther surface. Per level, a region (the cavity, at least the
   smallest candidate's area) whose outline (its pixels on the image border included, since
   what lies beyond is unseen) lies, for more than `ENCLOSED_FRACTION`, against regions
   nearer than its mean depth by more than `depth_jump_m`, joins the fewest of those, longest
   shared outline first, that hold that share (`cavity_groups`): one more candidate, scored
   and de-duplicated as the occluded-part unions (in one list with them). Four checks keep
   it to insides. The cavity is not planar (`non_planar`: more than half of its measured
   pixels lie farther than `CAVITY_RELIEF` * `depth_jump_m` from the plane fitted to them), as
   a container's inside, walls and bottom or a bowl, is not, while a hole that shows a flat
   surface below (a brick's hole over another brick) or a patch of a farther face that a
   nearer one encloses (a tin's lid beside its mantle, a handle beside an upturned pot) is. Its
   median depth is farther than the rim's measured pixels within `BAND_RADIUS_PX` of it by
   more than `depth_jump_m`: the rim is nearer where it meets the cavity too (a large slanted
   surface's mean depth says little about it), and a region mostly at the rim's depth (a face
   joined with the holes in it at a high threshold) is no inside. The group's outline is
   convex, as a container's silhouette is (its `solidity`, area over its convex hull's, at
   least `CAVITY_MIN_SOLIDITY`), while a lower object that a pile of nearer ones encloses
   makes a group that reaches out along them. And it is not the surface around the group
   seen through a hole (a washer's hole onto the table, its walls seen too): its median
   distance from the plane fitted to the measured depth around the group
   (`inverse_depth_plane`) is more than `depth_jump_m`. A container seen straight from above
   whose flat bottom fills its opening is as planar as a hole and stays two regions.
   Seen obliquely, a container's front wall hides the near part of its rim, and the inside
   runs on into the far rim without a step: the inside's outline meets the nearer front wall
   along less than half of it, and the two stay apart at every level. So, per level, a region
   that is no cavity union's inside, but that is curved and lies below its own outline (more
   than half of its pixels at least 3 px inside it lie farther than the plane fitted to its
   outline by more than `depth_jump_m`: `below_their_outlines`; a bowl's inside curves away
   from the camera, the faces of a brick or a tin towards it), and a nearer neighbour that
   passes the checks of a rim above (`inside_of_a_container`) are one more candidate
   (`front_wall_pairs`). These are de-duplicated after every other union, so that where a
   level's rim does enclose the inside, that union is kept rather than its part.
   A container's union (a cavity group or a front-wall pair) is the whole object, which every
   level cuts in two at its rim's depth step; when the threshold moves, the next level forms
   the same union again. So its `stability_score` is the larger of a region's (above) and its
   IoU with the container unions of the next level (`union_stability`): stable as long as the
   cut is, it can pass the pre-filter as a whole object should, while an occluded-part union,
   an object lying under a nearer one, keeps a region's.

The edge map's three cues, and then the levels of the hierarchy (steps 2 and 3, and the unions of
steps 4 and 5), are computed side by side on threads (`on_threads`); the records are the same on one.

The two confidence scores mean what SAM's mean:
- `predicted_iou` (boundary quality, [0, 1]): the mean edge strength `E` (maximum over
  each pixel's 3x3 neighbourhood) along the region's outline, image border excluded. A
  region whose outline runs along discontinuities all the way round scores near 1; one
  whose outline crosses smooth surfaces scores low. A region with no outline inside the
  image scores 0.
- `stability_score` ([0, 1]): the IoU between the region and the region of the next
  higher threshold that holds most of its pixels (for the highest threshold, the next
  lower one): a region that stays the same when the threshold moves is stable, as
  SAM's stability is the IoU of a mask binarised at two offsets of its threshold.
"""

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import TypeVar

import cv2
import numpy as np

from binpick.core.config import GeometricConfig
from binpick.core.depth import colour_guided_depth, nearest_label
from binpick.core.frame import Frame, Intrinsics
from binpick.proposals.records import MaskRecord, make_boxed_record, upsampled_record

BACKEND = "geometric"
COLOR_BLUR_PX = 1.5  # Gaussian sigma before colour gradients, pixels
# Edge-band relabelling by measured depth (`depth_band_relabel`): the disc, in pixels, in which
# an edge-band pixel looks for region interiors at its own depth (about the width of the band
# that the depth step and the crease cue mark beside a silhouette, 2 + 3 px, with a margin).
BAND_RADIUS_PX = 6
# Cost of a disc pixel's region for a band pixel: depth difference / depth_jump_m plus this
# times distance / BAND_RADIUS_PX, so depth decides and distance only breaks near-ties.
BAND_DISTANCE_WEIGHT = 0.1
# Speed only (the result is the same): the disc is sampled ring by ring, first out to this radius
# (pixels), then one pixel wider each time, and the band pixels with an own-region interior pixel at
# their depth in a ring are set aside before the next.
BAND_FIRST_PASS_PX = 2
_BAND_DY, _BAND_DX = (
    d.ravel() for d in np.mgrid[-BAND_RADIUS_PX : BAND_RADIUS_PX + 1, -BAND_RADIUS_PX : BAND_RADIUS_PX + 1]
)
_BAND_R = np.hypot(_BAND_DY, _BAND_DX)
_BAND_DISC = ((_BAND_R <= BAND_RADIUS_PX).reshape(2 * BAND_RADIUS_PX + 1, -1)).astype(np.uint8)
_IN_DISC = (_BAND_R > 0) & (_BAND_R <= BAND_RADIUS_PX)  # the disc's offsets less the centre, row-major
_BAND_DY, _BAND_DX, _BAND_R = _BAND_DY[_IN_DISC], _BAND_DX[_IN_DISC], _BAND_R[_IN_DISC]
_BAND_DISTANCE_COST = (BAND_DISTANCE_WEIGHT * _BAND_R / BAND_RADIUS_PX).astype(np.float32)
_BAND_RINGS = [
    (_BAND_R > inner) & (_BAND_R <= outer)
    for inner, outer in zip(  # (k,) bool masks of the disc's offsets
        (0, *range(BAND_FIRST_PASS_PX, BAND_RADIUS_PX)), range(BAND_FIRST_PASS_PX, BAND_RADIUS_PX + 1)
    )
]
# Seeds (`seed_pixels`): a pixel without measured depth whose disc of this radius (pixels) holds
# measured depths more than `depth_jump_m` apart lies in a band between two surfaces. A pixel
# anywhere in a band up to twice as wide sees both sides: a Kinect's shadow beside a 0.3 m step
# at 0.7 m is f b (1/z1 - 1/z2) = 525 px x 7.5 cm x 0.43 / m = 17 px wide.
SHADOW_RADIUS_PX = 12
# Seeds: a pixel without measured depth whose measured neighbours this near (pixels: its 8-neighbours) lie on one
# surface, and whose filled depth is on it, continues that surface; a pixel of the band of missing depth at an
# outline sees both sides. On the cell-shift development split a radius of 2 px gained 0.02-0.03 more on heavy
# dropout but lowered OSD's chosen masks by 0.016 (docs/lab-notes/2026-12-21-dropout-seeds.md).
BESIDE_RADIUS_PX = 1
_SHADOW_DISC = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * SHADOW_RADIUS_PX + 1, 2 * SHADOW_RADIUS_PX + 1))
_BESIDE_DISC = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * BESIDE_RADIUS_PX + 1, 2 * BESIDE_RADIUS_PX + 1))
# Noise levels (`levels_above_noise`): where the sensor's noise on flat faces reaches a threshold, the
# pixels below it break into noise-sized pieces, and the level's components outnumber the next level's
# many times over. On the cell-shift development split (generator seed 2, 4 scenes per setting), such
# levels (camera at 1.3-1.5 m, a 1400 px lens, 1280x960) had 8.0-29 times the next level's components,
# every other level at most 6.1; the default data at most 4.7, the OSD frames 3.6
# (docs/lab-notes/2026-12-21-proposer-fragmentation.md). Between the two.
NOISE_LEVEL_SPLIT = 7.0
# A region is enclosed by others (a fragment by its region, `fragment_hosts`; a cavity by nearer ones,
# `cavity_groups`) when they hold more than this share of its outline, a majority; the image border
# counts against it (what lies beyond is unseen).
ENCLOSED_FRACTION = 0.5
# Cavity unions (`non_planar`): a cavity is curved when its median distance from its plane is more
# than this times `depth_jump_m`. A plane's measured depths lie off it by the sensor's noise only (a
# Kinect's sigma is about 1.5 mm at 1 m, so half of them within 0.67 sigma = 1 mm; `depth_jump_m`, a
# full step of the edge map, is some 5 sigma), while a container's inside, walls and bottom or a
# bowl, bends away from any one plane by a good part of its radius (the inner wall of a cup of 4 cm
# radius seen obliquely: about 1 cm). Half a full step is 4 noise medians at 1 m; the noise's median
# reaches it only at 2 m (sigma 6 mm), beyond a tabletop or bin camera's range.
CAVITY_RELIEF = 0.5
CAVITY_SAMPLE_STRIDE_PX = 2  # `non_planar` samples every second pixel of every second row: a quarter of the work
# Oblique containers (`below_their_outlines`): a region's interior, the pixels this far (pixels) inside
# its outline, clear of the mixed pixels along it.
CONCAVITY_INSET_PX = 3
# Oblique containers (`front_wall_pairs`): a front wall runs along the near side of the inside's outline,
# a good part of it (a fifth to a third of the development bowl's), not a corner: at least this share.
FRONT_WALL_MIN_SHARE = 0.1
# Cavity unions (`inside_of_a_container`): a container's silhouette, its rim and wall seen from any side,
# is convex; the group's area is at least this share of its convex hull's (a real outline's ragged
# pixels and a handle cost a few per cent; a pile of objects around a lower one far more).
CAVITY_MIN_SOLIDITY = 0.9


Item, Result = TypeVar("Item"), TypeVar("Result")


def on_threads(function: Callable[[Item], Result], items: Sequence[Item]) -> list[Result]:
    """`[function(item) for item in items]` for independent items (the cues of the edge map, the
    levels of the hierarchy), side by side on as many threads as OpenCV may use
    (`cv2.getNumThreads()`: the machine's cores, or a worker process's share of them,
    `binpick.proposals.executors.limit_threads`). Their work is mostly OpenCV and NumPy calls, which
    release the GIL; the result is the same as one after the other."""
    threads = min(len(items), cv2.getNumThreads())
    if threads <= 1:
        return [function(item) for item in items]
    with ThreadPoolExecutor(threads) as pool:
        return list(pool.map(function, items))


def depth_discontinuity(depth_m: np.ndarray, depth_jump_m: float, span_px: int, slope_px: int) -> np.ndarray:
    """(H, W) in [0, 1]: the depth step across each pixel that no adjacent slope explains, over `depth_jump_m`.

    Along rows and columns, for k = 1..span_px, the step is `z[+k] - z[-k]` (metres, the
    pixels k to either side; offsets above 1 let a step blurred over a few pixels, such
    as a sensor's missing band at an outline filled by inpainting, still read as one).
    The slopes just outside it, `z[-k] - z[-k - slope_px]` and
    `z[+k + slope_px] - z[+k]`, are scaled to the step's 2k pixels; a continuous surface,
    planar or with a crease between the two sides, steps by an amount between the two.
    The residual is how far the step lies outside that interval (0 inside it); the
    largest residual over k and both directions is the discontinuity.
    """
    h, w = depth_m.shape
    c = span_px + slope_px
    padded = np.pad(depth_m, c, mode="edge")

    def shifted(dy: int, dx: int) -> np.ndarray:
        return padded[c + dy : c + dy + h, c + dx : c + dx + w]

    residual = np.zeros_like(depth_m)
    for dy, dx in ((0, 1), (1, 0)):
        for k in range(1, span_px + 1):
            before, after = shifted(-k * dy, -k * dx), shifted(k * dy, k * dx)
            step = after - before
            scale = 2 * k / slope_px
            slope_before = (before - shifted(-(k + slope_px) * dy, -(k + slope_px) * dx)) * scale
            slope_after = (shifted((k + slope_px) * dy, (k + slope_px) * dx) - after) * scale
            low, high = np.minimum(slope_before, slope_after), np.maximum(slope_before, slope_after)
            residual = np.maximum(residual, np.maximum(step - high, 0) + np.maximum(low - step, 0))
    return np.clip(residual / depth_jump_m, 0.0, 1.0)


def surface_normals(depth_m: np.ndarray, intrinsics: Intrinsics, step_px: int) -> np.ndarray:
    """Unit normals (H, W, 3) in the camera frame from central differences `step_px` apart."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    points = intrinsics.backproject(u, v, depth_m).astype(np.float32)
    padded = np.pad(points, ((step_px, step_px), (step_px, step_px), (0, 0)), mode="edge")
    du = padded[step_px:-step_px, 2 * step_px :] - padded[step_px:-step_px, : -2 * step_px]
    dv = padded[2 * step_px :, step_px:-step_px] - padded[: -2 * step_px, step_px:-step_px]
    normals = np.cross(du, dv)
    return normals / (np.linalg.norm(normals, axis=2, keepdims=True) + 1e-12)


def crease_strength(depth_m: np.ndarray, intrinsics: Intrinsics, cfg: GeometricConfig) -> np.ndarray:
    """(H, W) in [0, 1]: normal angle across each pixel, convex creases down-weighted.

    `depth_m` (H, W) metres should be smoothed already (see `edge_map`). Next to a depth
    discontinuity the normals straddle the step and read as a crease too, which only
    widens the edge band there.
    """
    s = cfg.normal_step_px
    normals = surface_normals(depth_m, intrinsics, s)
    padded_n = np.pad(normals, ((s, s), (s, s), (0, 0)), mode="edge")
    padded_z = np.pad(depth_m, s, mode="edge")
    strength = np.zeros(depth_m.shape, dtype=np.float32)
    for (a_rows, a_cols), (b_rows, b_cols) in (
        ((slice(s, -s), slice(0, -2 * s)), (slice(s, -s), slice(2 * s, None))),  # left / right
        ((slice(0, -2 * s), slice(s, -s)), (slice(2 * s, None), slice(s, -s))),  # up / down
    ):
        cos = np.clip(np.sum(padded_n[a_rows, a_cols] * padded_n[b_rows, b_cols], axis=2), -1.0, 1.0)
        angle = np.minimum(np.degrees(np.arccos(cos)) / cfg.crease_angle_deg, 1.0)
        # Convex (ridge towards the camera): the pixel is nearer than the mean of the two sides.
        convex = padded_z[a_rows, a_cols] + padded_z[b_rows, b_cols] - 2 * depth_m > 0
        strength = np.maximum(strength, np.where(convex, cfg.convex_crease_weight, 1.0) * angle)
    return np.clip(strength, 0.0, 1.0)


def color_edges(rgb: np.ndarray, contrast: float) -> np.ndarray:
    """(H, W) in [0, 1]: largest per-channel Sobel gradient magnitude over `contrast`."""
    blurred = cv2.GaussianBlur(rgb, (0, 0), COLOR_BLUR_PX).astype(np.float32)
    gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3) / 8
    return np.clip(np.sqrt(gx**2 + gy**2).max(axis=2) / contrast, 0.0, 1.0)


def edge_map(frame: Frame, depth: np.ndarray, cfg: GeometricConfig) -> np.ndarray:
    """The combined edge strength (H, W) float32 in [0, 1] of a frame and its inpainted depth
    (H, W) metres (`colour_guided_depth`); all-missing depth leaves colour edges only."""
    cues = [lambda: cfg.color_edge_weight * color_edges(frame.rgb, cfg.color_contrast)]
    if np.isfinite(depth).all():
        # Edge-preserving smoothing: sensor noise is averaged out within a surface, steps
        # larger than `depth_jump_m` are kept sharp.
        smooth = cv2.bilateralFilter(depth, -1, cfg.depth_jump_m, cfg.normal_smoothing_px)
        cues += [
            lambda: depth_discontinuity(smooth, cfg.depth_jump_m, cfg.depth_jump_span_px, cfg.depth_slope_px),
            lambda: crease_strength(smooth, frame.intrinsics, cfg),
        ]
    return np.maximum.reduce(on_threads(lambda cue: cue(), cues)).astype(np.float32)


def join_most_similar_neighbour(markers: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Labels (H, W) int32 where watershed-line pixels (-1) join a 4-neighbour's region.

    A line pixel takes the label of its labelled 4-neighbour of the most similar colour
    (summed absolute 8-bit difference of `rgb` (H, W, 3) uint8), in two rounds. In the
    first only the line pixels with no line neighbour more similar still join; in the
    second the rest do, so that a pixel at a region's corner, whose labelled neighbours
    all lie across the colour edge, joins through its neighbour on the line the region it
    looks like. Line pixels with no labelled neighbour after that stay -1.
    """
    h, w = markers.shape
    labels = markers.ravel().copy()
    colour = rgb.reshape(-1, 3)
    ys, xs = np.nonzero(markers < 0)
    line = ys * w + xs
    neighbour_y = ys[:, None] + np.array([0, 0, 1, -1])
    neighbour_x = xs[:, None] + np.array([1, -1, 0, 0])
    inside = (neighbour_y >= 0) & (neighbour_y < h) & (neighbour_x >= 0) & (neighbour_x < w)
    neighbour = np.where(inside, neighbour_y * w + neighbour_x, line[:, None])  # (n, 4) flat indices
    far = np.iinfo(np.int32).max
    per_channel = colour[neighbour].astype(np.int32) - colour[line][:, None].astype(np.int32)  # (n, 4, 3)
    difference = np.where(inside, np.abs(per_channel).sum(axis=2), far)
    rows = np.arange(len(line))
    for patient in (True, False):
        neighbour_label = labels[neighbour]
        labelled_difference = np.where(neighbour_label > 0, difference, far)
        best = labelled_difference.argmin(axis=1)
        joining = (labels[line] < 0) & (labelled_difference[rows, best] < far)
        if patient:
            line_difference = np.where(neighbour_label < 0, difference, far).min(axis=1)
            joining &= labelled_difference[rows, best] <= line_difference
        labels[line[joining]] = neighbour_label[rows, best][joining]
    return labels.reshape(h, w)


def disc_samples(
    inner: np.ndarray, depth_m: np.ndarray, index: np.ndarray, z: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(n, k) interior labels (0: none) and (n, k) |depth difference| (m) at `k` disc `offsets`.

    `inner` and `depth_m`: (H + 2R, W + 2R) arrays padded by R = `BAND_RADIUS_PX` (labels 0 in
    the padding); `index` (n,) flat indices of the pixels in them, `z` (n,) their depths,
    `offsets` (k,) flat offsets.
    """
    at = index[:, None] + offsets
    return inner.ravel()[at], np.abs(depth_m.ravel()[at] - z[:, None])


def own_region_at_depth(
    neighbour: np.ndarray, difference: np.ndarray, own: np.ndarray, depth_jump_m: float
) -> np.ndarray:
    """(n,) bool: whether any of the `disc_samples` (`neighbour` labels, `difference` metres, (n, k))
    is an interior pixel of the pixel's own region `own` (n,) within `depth_jump_m` of its depth."""
    return ((neighbour == own[:, None]) & (difference <= depth_jump_m)).any(axis=1)


def depth_band_relabel(
    labels: np.ndarray, interior: np.ndarray, depth_m: np.ndarray, measured: np.ndarray, depth_jump_m: float
) -> np.ndarray:
    """Labels (H, W) int32 with edge-band pixels moved to the region their measured depth belongs to.

    `labels` (H, W) int32 >= 1: every pixel's region; `interior` (H, W) bool: the pixels of the
    regions' seed components (below the threshold), the rest is the edge band; `depth_m`
    (H, W) float32 metres (inpainted, finite where there is depth); `measured` (H, W) bool: the
    pixels whose depth the sensor measured (not inpainted). A band pixel with measured depth
    whose own region's interior pixels within `BAND_RADIUS_PX` all differ from its depth by more
    than `depth_jump_m`, while another region's interior within that disc holds a pixel of cost
    (|depth difference| / `depth_jump_m` + `BAND_DISTANCE_WEIGHT` * distance / `BAND_RADIUS_PX`)
    below 1, joins the region of the lowest-cost pixel (first in row-major offset order on a tie).
    Only band pixels with another region's interior in their disc are examined (a morphological
    minimum and maximum of the interior labels over the disc find them), ring by ring (`_BAND_RINGS`):
    those with an own-region interior pixel at their depth in a ring are set aside before the next.
    Returns a new array (or `labels` itself when nothing moves).
    """
    r, w = BAND_RADIUS_PX, labels.shape[1]
    inner = np.where(interior, labels, 0)
    highest = cv2.dilate(inner.astype(np.float32), _BAND_DISC)
    lowest = cv2.erode(np.where(interior, labels, np.inf).astype(np.float32), _BAND_DISC)
    ys, xs = np.nonzero(~interior & measured & ((highest > labels) | (lowest < labels)))
    if ys.size == 0:
        return labels
    inner_p = np.pad(inner, r)
    depth_p = np.pad(np.nan_to_num(depth_m.astype(np.float32)), r)
    offsets = (_BAND_DY * (w + 2 * r) + _BAND_DX).astype(np.int32)
    index = ((ys + r) * (w + 2 * r) + xs + r).astype(np.int32)
    own, z = labels[ys, xs], depth_m[ys, xs].astype(np.float32)
    for ring in _BAND_RINGS:  # an own-region pixel at the same depth within the disc keeps a pixel's region
        alone = ~own_region_at_depth(*disc_samples(inner_p, depth_p, index, z, offsets[ring]), own, depth_jump_m)
        ys, xs, index, own, z = ys[alone], xs[alone], index[alone], own[alone], z[alone]
    neighbour, difference = disc_samples(inner_p, depth_p, index, z, offsets)
    cost = np.where(neighbour > 0, difference / depth_jump_m + _BAND_DISTANCE_COST, np.inf)
    rows, best = np.arange(ys.size), np.argmin(cost, axis=1)
    move = (cost[rows, best] < 1.0) & (neighbour[rows, best] != own)
    ys, xs, best_label = ys[move], xs[move], neighbour[rows, best][move]
    out = labels.copy()
    out[ys, xs] = best_label
    return out


def seed_pixels(depth_m: np.ndarray, measured: np.ndarray, filled_m: np.ndarray, depth_jump_m: float) -> np.ndarray:
    """(H, W) bool: the pixels that may seed a region (module docstring, step 2).

    Those with measured depth (`measured` (H, W) bool; `depth_m` (H, W) metres there), and
    those without whose filled depth (`filled_m` (H, W) metres, `colour_guided_depth`) can be
    trusted:
    - the measured depths within SHADOW_RADIUS_PX of them lie within `depth_jump_m` of each
      other (a hole in one surface, such as the speckle of a dark or shiny face), or none is
      that near;
    - or the filled depth lies within `depth_jump_m` of the farthest of them (the surface
      behind: a shadow band's table);
    - or the measured depths within BESIDE_RADIUS_PX lie on one surface and the filled depth
      on it (a face that lost its depth around a hole onto the floor continues the face beside it).
    A pixel whose filled depth lies between two surfaces is not: inpainting fills a sensor's
    shadow band beside an object with a smooth ramp from the object down to the table, with no
    depth edge to stop a region, so colour decides its pixels' regions; nor is a pixel of the
    thin band at an outline between two surfaces, which would join them.
    """
    none = 1e6  # metres: stands for "no measured depth" in the minimum and maximum filters
    for_minimum = np.where(measured, depth_m, none).astype(np.float32)
    for_maximum = np.where(measured, depth_m, -none).astype(np.float32)
    nearest, farthest = cv2.erode(for_minimum, _SHADOW_DISC), cv2.dilate(for_maximum, _SHADOW_DISC)
    beside_nearest, beside_farthest = cv2.erode(for_minimum, _BESIDE_DISC), cv2.dilate(for_maximum, _BESIDE_DISC)
    behind = np.abs(filled_m - farthest) <= depth_jump_m
    one_beside = (beside_nearest < none) & (beside_farthest - beside_nearest <= depth_jump_m)
    continues = one_beside & (np.abs(filled_m - beside_nearest) <= depth_jump_m)
    return measured | ~(farthest - nearest > depth_jump_m) | behind | continues


def interior_components(
    edges: np.ndarray, threshold: float, min_area_px: float, seeds: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The 4-connected components of `edges < threshold` among the `seeds` (H, W) bool: their
    labels (H, W) int32 (0: the other pixels) and, per label, whether it is smaller than
    `min_area_px` (label 0 counts as small)."""
    interior = ((edges < threshold) & seeds).astype(np.uint8)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(interior, connectivity=4)
    small = stats[:, cv2.CC_STAT_AREA] < min_area_px
    small[0] = True  # label 0: the pixels at or above the threshold
    return labels, small


def levels_above_noise(components: Sequence[tuple[np.ndarray, np.ndarray]]) -> int:
    """How many of the levels, given by their `interior_components` in ascending order of
    threshold, lie at the edge map's noise floor (module docstring, step 2): from the lowest up,
    while a level's components of at least the minimum area outnumber the next level's more than
    `NOISE_LEVEL_SPLIT` times, it is left out. The index of the first level kept."""
    counts = [int((~small).sum()) for _, small in components]
    first = 0
    while first + 1 < len(counts) and counts[first] > NOISE_LEVEL_SPLIT * counts[first + 1]:
        first += 1
    return first


def regions_below(
    components: tuple[np.ndarray, np.ndarray],
    rgb: np.ndarray,
    depth_m: np.ndarray,
    measured: np.ndarray,
    depth_jump_m: float,
) -> np.ndarray:
    """Labels (H, W) int32 1..n: the level's `interior_components` of `edges < threshold` among
    the seed pixels (`seed_pixels`), those of at least the minimum area.

    Every other pixel (edge pixels, pixels that may not seed, smaller components) joins a
    region by OpenCV's marker watershed on the colour image (`rgb` (H, W, 3) uint8): flooding from the
    regions in order of colour difference, so that an edge band joins the side it looks
    like (a brick's steep side face joins the brick, not the floor). The watershed's
    lines join a region by `join_most_similar_neighbour`, any left by their nearest region.
    Last, edge-band pixels with measured depth (`measured` (H, W) bool; `depth_m` (H, W) the
    inpainted depth, metres) move to the region at their depth (`depth_band_relabel`).
    """
    labels, small = components
    if small.all():  # no region large enough: the whole image is one region
        return np.ones(labels.shape, dtype=np.int32)
    compact = np.cumsum(~small).astype(np.int32)
    compact[small] = 0
    markers = compact[labels]
    cv2.watershed(np.ascontiguousarray(rgb[:, :, ::-1]), markers)
    markers = join_most_similar_neighbour(markers, rgb)
    markers = nearest_label(markers)  # lines with no labelled 4-neighbour: nearest region
    return depth_band_relabel(markers, compact[labels] > 0, depth_m, measured, depth_jump_m)


def outline_strength(edges: np.ndarray) -> np.ndarray:
    """(H, W): the edge strength `edges` (H, W) float32, each pixel's the maximum over its 3x3 neighbourhood."""
    return cv2.dilate(edges, np.ones((3, 3), np.uint8))


def boundary_quality(labels: np.ndarray, strength: np.ndarray) -> np.ndarray:
    """Per label (n + 1,) of `labels` (H, W) the mean of `strength` (H, W; `outline_strength`)
    along its outline; 0 with no outline."""
    n = int(labels.max())
    outline = np.zeros(labels.shape, dtype=bool)
    differs_x = labels[:, 1:] != labels[:, :-1]
    differs_y = labels[1:, :] != labels[:-1, :]
    outline[:, 1:] |= differs_x
    outline[:, :-1] |= differs_x
    outline[1:, :] |= differs_y
    outline[:-1, :] |= differs_y
    total = np.bincount(labels[outline], weights=strength[outline], minlength=n + 1)
    count = np.bincount(labels[outline], minlength=n + 1)
    return np.where(count > 0, total / np.maximum(count, 1), 0.0)


def overlap_counts(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n_a + 1, n_b + 1) pixel counts of each pair of labels of two label images."""
    n_b = int(b.max()) + 1
    counts = np.bincount((a.astype(np.int64) * n_b + b).ravel(), minlength=(int(a.max()) + 1) * n_b)
    return counts.reshape(-1, n_b)


def outline_distance(labels: np.ndarray) -> np.ndarray:
    """(H, W) float32 distance in pixels of each pixel to the nearest region outline of `labels`
    (H, W): a label image as float32 (labels below 2**24 are exact), or a mask as uint8 0 and 1."""
    outline = cv2.morphologyEx(labels, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    return cv2.distanceTransform((~outline).astype(np.uint8), cv2.DIST_L2, 3)


def interior_point(mask: np.ndarray, distance: np.ndarray) -> list[float]:
    """(x, y) pixel of `mask` (H, W) farthest from any region outline."""
    y, x = np.unravel_index(np.argmax(np.where(mask, distance, -1.0)), mask.shape)
    return [float(x), float(y)]


@dataclass(frozen=True)
class Candidate:
    level: int
    label: int
    area: int
    predicted_iou: float
    stability_score: float


def stability_level(count: int, k: int) -> int:
    """The level, of `count`, whose labels a region of level `k` is compared with for its stability:
    the next higher threshold's, for the highest the next lower one's (itself when there is one level)."""
    return k + 1 if k + 1 < count else k - 1 if k > 0 else k


def level_overlaps(levels: list[np.ndarray]) -> dict[tuple[int, int], np.ndarray]:
    """`overlap_counts` of the levels (i, j) for every i != j, (j, i) as the transpose of (i, j),
    and of a single level with itself (its `stability_level`)."""
    if len(levels) == 1:
        return {(0, 0): overlap_counts(levels[0], levels[0])}
    overlaps = {}
    for i in range(len(levels)):
        for j in range(i + 1, len(levels)):
            overlaps[(i, j)] = overlap_counts(levels[i], levels[j])
            overlaps[(j, i)] = overlaps[(i, j)].T
    return overlaps


def stability_scores(overlaps: dict[tuple[int, int], np.ndarray], count: int) -> list[np.ndarray]:
    """Per level of `count`, per label: IoU with the region of the next higher (last level: lower)
    threshold holding most of it; `overlaps` are the levels' `level_overlaps`."""
    scores = []
    for k in range(count):
        counts = overlaps[(k, stability_level(count, k))]
        best = counts.argmax(axis=1)
        intersection = counts[np.arange(len(best)), best]
        union = counts.sum(axis=1) + counts.sum(axis=0)[best] - intersection
        scores.append(intersection / np.maximum(union, 1))
    return scores


def non_max_suppression(
    candidates: list[Candidate], overlaps: dict[tuple[int, int], np.ndarray], iou_threshold: float
) -> list[Candidate]:
    """Greedy mask-IoU NMS in order of predicted_iou (exact IoU from label co-occurrence, the
    levels' `level_overlaps`)."""
    order = sorted(candidates, key=lambda c: -c.predicted_iou)
    kept: list[Candidate] = []
    # Per level, its kept candidates' labels and areas (the first `count[level]` of each array).
    labels = {c.level: np.zeros(len(order), dtype=np.int64) for c in order}
    areas = {level: np.zeros(len(order), dtype=np.int64) for level in labels}
    count = dict.fromkeys(labels, 0)
    for candidate in order:
        duplicate = False
        for level, n in count.items():
            if level == candidate.level or n == 0:
                continue  # regions of one level are disjoint
            intersection = overlaps[(candidate.level, level)][candidate.label, labels[level][:n]]
            if (intersection / (candidate.area + areas[level][:n] - intersection) > iou_threshold).any():
                duplicate = True
                break
        if not duplicate:
            kept.append(candidate)
            n = count[candidate.level]
            labels[candidate.level][n], areas[candidate.level][n] = candidate.label, candidate.area
            count[candidate.level] = n + 1
    return kept


def region_depths(labels: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
    """Per label (n + 1,) of `labels` (H, W) int32 the mean of `depth_m` (H, W) metres over its
    pixels with a finite depth (NaN where the sensor measured none); NaN for a label without any."""
    n = int(labels.max()) + 1
    measured = np.isfinite(depth_m).ravel()
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.bincount(labels.ravel()[measured], weights=depth_m.ravel()[measured], minlength=n) / np.bincount(
            labels.ravel()[measured], minlength=n
        )


def region_adjacency(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pairs of 4-neighbouring regions of `labels` (H, W) int32: (m,) labels p, (m,) labels q > p,
    and (m,) the length of their shared outline (4-neighbouring pixel pairs of the two)."""
    n = int(labels.max()) + 1
    keys = []  # p * n + q of each pair p < q of 4-neighbouring pixels' labels
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        touching = a != b
        a, b = a[touching].astype(np.int64), b[touching].astype(np.int64)
        keys.append(np.minimum(a, b) * n + np.maximum(a, b))
    pairs, length = np.unique(np.concatenate(keys), return_counts=True)
    return pairs // n, pairs % n, length


@dataclass(frozen=True)
class RegionGraph:
    """The regions of one level as the threshold cuts them, as the fragments and the unions see them
    (module docstring, steps 3 to 5), computed once for all (`region_graph`)."""

    labels: np.ndarray  # (H, W) int32
    boxes: np.ndarray  # (n + 1, 4) per label (`region_boxes`)
    area: np.ndarray  # (n + 1,) per label, pixels
    depth: np.ndarray  # (n + 1,) per label, the mean measured depth (`region_depths`), metres
    adjacency: tuple[np.ndarray, np.ndarray, np.ndarray]  # `region_adjacency`
    # Each pair of `adjacency` both ways: (2m,) labels a, (2m,) their neighbours b, (2m,) shared outline length
    neighbours: tuple[np.ndarray, np.ndarray, np.ndarray]
    outline: np.ndarray  # (n + 1,) per label, `outline_lengths`


def region_graph(labels: np.ndarray, depth_m: np.ndarray) -> RegionGraph:
    """The `RegionGraph` of `labels` (H, W) int32; `depth_m` (H, W) metres, NaN where the sensor
    measured none."""
    adjacency = region_adjacency(labels)
    p, q, length = adjacency
    return RegionGraph(
        labels,
        *region_boxes(labels),
        region_depths(labels, depth_m),
        adjacency,
        (np.concatenate([p, q]), np.concatenate([q, p]), np.concatenate([length, length])),
        outline_lengths(labels, adjacency),
    )


def occluded_part_pairs(
    graph: RegionGraph, depth_jump_m: float, min_area_px: float, max_area_px: float
) -> list[tuple[int, int]]:
    """Pairs (a, b), a < b, of regions of a level (`graph`) that may be one object seen on both
    sides of a nearer one (module docstring, step 4): a region's depth is the mean of its measured
    pixels (a region without any is in no pair). Each part has at least `min_area_px` pixels, the
    two together at most `max_area_px`."""
    area, mean_depth = graph.area, graph.depth
    neighbours: dict[int, set[int]] = {}
    for a, b in zip(*(side.tolist() for side in graph.neighbours[:2])):
        neighbours.setdefault(a, set()).add(b)
    found = set()
    for nearer, around in neighbours.items():
        behind = sorted(
            r for r in around if mean_depth[r] - mean_depth[nearer] > depth_jump_m and area[r] >= min_area_px
        )
        for i, first in enumerate(behind):
            for second in behind[i + 1 :]:
                if (
                    second not in neighbours[first]
                    and area[first] + area[second] <= max_area_px
                    and abs(mean_depth[first] - mean_depth[second]) <= depth_jump_m
                ):
                    found.add((first, second))
    return sorted(found)


def outline_lengths(labels: np.ndarray, adjacency: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Per label (n + 1,) of `labels` (H, W) int32 the length of its outline: its 4-neighbouring
    pixel pairs with other regions (`adjacency`, the `region_adjacency` of `labels`) plus its
    pixels on the image border (what lies beyond is unseen)."""
    p, q, length = adjacency
    n = int(labels.max()) + 1
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    return np.bincount(p, length, n) + np.bincount(q, length, n) + np.bincount(edge, minlength=n)


def fragment_hosts(graph: RegionGraph, min_area_px: float, depth_m: np.ndarray, depth_jump_m: float) -> np.ndarray:
    """Per label (n + 1,) of a level's regions (`graph`) the region it belongs to: itself, or for a
    fragment (module docstring, step 3) the region that holds it. A fragment is a region of fewer
    than `min_area_px` pixels that shares more than `ENCLOSED_FRACTION` of its outline
    (`outline_lengths`) with one region of at least `min_area_px`, and whose median depth is not
    farther than that region's measured pixels within `BAND_RADIUS_PX` of it by more than
    `depth_jump_m`. `depth_m` (H, W) metres, NaN where the sensor measured none (a fragment or a
    border without any decides by its outline alone)."""
    labels, boxes, area = graph.labels, graph.boxes, graph.area
    inner, outer, shared = graph.neighbours
    pairs = (area[inner] < min_area_px) & (area[outer] >= min_area_px)
    inner, outer, shared = inner[pairs], outer[pairs], shared[pairs]
    order = np.lexsort((-shared, inner))  # by fragment, the longest shared outline first
    first = order[np.r_[True, inner[order][1:] != inner[order][:-1]]] if order.size else order
    enclosed = shared[first] > ENCLOSED_FRACTION * graph.outline[inner[first]]
    fragments, hosts = inner[first][enclosed], outer[first][enclosed]
    lookup = np.arange(len(area), dtype=labels.dtype)
    for fragment, host in zip(fragments.tolist(), hosts.tolist()):
        window = band_window(boxes, [fragment], labels.shape)
        z, labels_near = depth_m[window], labels[window]
        own, measured = labels_near == fragment, np.isfinite(z)
        host_beside = beside(own, labels_near == host, measured)
        if (
            (own & measured).any()
            and host_beside.any()
            and np.median(z[own & measured]) - np.median(z[host_beside]) > depth_jump_m
        ):
            continue  # a farther surface seen through a small hole in the host
        lookup[fragment] = host
    return lookup


def cavity_groups(
    graph: RegionGraph, depth_m: np.ndarray, depth_jump_m: float, min_area_px: float, max_area_px: float
) -> list[tuple[int, ...]]:
    """Groups (c, r1, r2, ...), r1 < r2 < ..., of regions of a level (`graph`) that may be one
    concave object: a region c (the cavity) of at least `min_area_px` pixels and the fewest
    regions r (its rim), each with a mean depth nearer than c's by more than `depth_jump_m`, that
    hold, longest shared outline first, more than `ENCLOSED_FRACTION` of c's outline (its
    4-neighbouring pixel pairs with other regions plus its pixels on the image border); the
    group together at most `max_area_px` pixels, and kept where the cavity is `non_planar` and
    `inside_of_a_container` (module docstring, step 5). `depth_m` (H, W) metres, NaN where the
    sensor measured none (a region without any is in no group)."""
    labels, boxes, area, mean_depth, outline = graph.labels, graph.boxes, graph.area, graph.depth, graph.outline
    inner, outer, shared = graph.neighbours
    with np.errstate(invalid="ignore"):
        nearer = (mean_depth[inner] - mean_depth[outer] > depth_jump_m) & (area[inner] >= min_area_px)
    inner, outer, shared = inner[nearer], outer[nearer], shared[nearer]
    order = np.lexsort((-shared, inner))  # by cavity, the longest shared outline first
    inner, outer, shared = inner[order], outer[order], shared[order]
    starts = np.flatnonzero(np.r_[True, inner[1:] != inner[:-1]]) if inner.size else np.zeros(0, int)
    enclosed = []  # (cavity, rim) of the groups within the area bound
    for start, stop in zip(starts, np.r_[starts[1:], inner.size].astype(int)):
        cavity = int(inner[start])
        held = np.cumsum(shared[start:stop])
        k = int(np.searchsorted(held, ENCLOSED_FRACTION * outline[cavity], side="right"))
        if k < stop - start and area[cavity] + area[outer[start : start + k + 1]].sum() <= max_area_px:
            enclosed.append((cavity, outer[start : start + k + 1]))
    curved = non_planar(labels, depth_m, np.array([cavity for cavity, _ in enclosed], dtype=np.int64), depth_jump_m)
    return [
        (cavity, *sorted(rim.tolist()))
        for (cavity, rim), bent in zip(enclosed, curved)
        if bent and inside_of_a_container(labels, depth_m, boxes, cavity, rim, depth_jump_m)
    ]


def front_wall_pairs(
    graph: RegionGraph,
    depth_m: np.ndarray,
    depth_jump_m: float,
    min_area_px: float,
    max_area_px: float,
    enclosed: set[int],
) -> list[tuple[int, int]]:
    """Pairs (c, f) of regions of a level (`graph`) that may be a container seen obliquely (module
    docstring, step 5): c (the inside, at least `min_area_px` pixels, not one of the level's
    `enclosed` cavities) lies `below_their_outlines` and is `non_planar`, and f, a neighbour whose mean
    depth is nearer than c's by more than `depth_jump_m` and that holds at least
    `FRONT_WALL_MIN_SHARE` of c's outline (`outline_lengths`), is its front wall by the checks of
    `inside_of_a_container`; the two together at most `max_area_px` pixels. `depth_m` (H, W)
    metres, NaN where the sensor measured none."""
    labels, boxes, area, mean_depth = graph.labels, graph.boxes, graph.area, graph.depth
    inner, outer, shared = graph.neighbours
    with np.errstate(invalid="ignore"):
        nearer = (
            (mean_depth[inner] - mean_depth[outer] > depth_jump_m)
            & (area[inner] >= min_area_px)
            & (area[inner] + area[outer] <= max_area_px)
            & ~np.isin(inner, list(enclosed))
            & (shared >= FRONT_WALL_MIN_SHARE * graph.outline[inner])
        )
    inner, outer = inner[nearer], outer[nearer]
    candidates = np.unique(inner)
    concave = candidates[below_their_outlines(labels, depth_m, candidates, depth_jump_m)]
    insides = set(concave[non_planar(labels, depth_m, concave, depth_jump_m)].tolist())
    return [
        (c, f)
        for c, f in zip(inner.tolist(), outer.tolist())
        if c in insides and inside_of_a_container(labels, depth_m, boxes, c, np.array([f]), depth_jump_m)
    ]


def region_planes(
    which: np.ndarray, v: np.ndarray, u: np.ndarray, z: np.ndarray, k: int, depth_jump_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per region (k,) the coefficients a, b, c of its plane 1 / depth = a v + b u + c (a plane's
    inverse depth is affine in the pixel coordinates v, u), fitted by least squares to its pixels
    (m,): region index `which` in [0, k), pixel row `v`, column `u`, depth `z` metres; then again to
    the pixels within `depth_jump_m` of the first fit (a mixed pixel at an outline, a sensor
    outlier). All regions are fitted at once (per-region sums of the normal equations); a region
    without 3 pixels off one line fits its plane exactly."""
    inverse = 1.0 / z
    terms = (v * v, v * u, v, u * u, u, np.ones_like(v))
    weight = np.ones_like(v)
    for refit in range(2):
        vv, vu, v1, uu, u1, n = (np.bincount(which, weight * term, k) for term in terms)
        normal = np.stack([vv, vu, v1, vu, uu, u1, v1, u1, n], axis=1).reshape(-1, 3, 3)
        moment = np.stack([np.bincount(which, weight * term * inverse, k) for term in (v, u, terms[-1])], axis=1)
        a, b, c = (np.linalg.pinv(normal) @ moment[:, :, None])[:, :, 0].T
        if not refit:
            with np.errstate(divide="ignore"):
                weight = (np.abs(z - 1.0 / (a[which] * v + b[which] * u + c[which])) <= depth_jump_m).astype(np.float64)
    return a, b, c


def region_pixels(
    labels: np.ndarray, depth_m: np.ndarray, regions: np.ndarray, pixels: np.ndarray | None, step: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(which, v, u, z) of the measured pixels of `regions` (k,) (distinct labels of `labels` (H, W)
    int32) among `pixels` (H, W) bool (None: all), sampled every `step` along rows and columns: the
    index of each one's region in `regions`, its row and column (float64) and depth (metres,
    `depth_m` (H, W), NaN where none)."""
    lookup = np.full(int(labels.max()) + 1, -1, dtype=np.int64)
    lookup[regions] = np.arange(len(regions))
    index, sampled = lookup[labels[::step, ::step]], depth_m[::step, ::step]
    among = (index >= 0) & np.isfinite(sampled)
    rows, columns = np.nonzero(among if pixels is None else among & pixels[::step, ::step])
    return (
        index[rows, columns],
        step * rows.astype(np.float64),
        step * columns.astype(np.float64),
        sampled[rows, columns].astype(np.float64),
    )


def non_planar(labels: np.ndarray, depth_m: np.ndarray, regions: np.ndarray, depth_jump_m: float) -> np.ndarray:
    """(k,) bool: per region of `regions` (k,) (distinct labels of `labels` (H, W) int32), whether
    more than half of its measured pixels (`depth_m` (H, W) metres, NaN where none) lie farther than
    `CAVITY_RELIEF` * `depth_jump_m` from its plane (`region_planes`). The pixels are sampled every
    `CAVITY_SAMPLE_STRIDE_PX` along rows and columns; a region without 3 sampled measured pixels off
    one line fits its plane exactly, so is planar."""
    k = len(regions)
    which, v, u, z = region_pixels(labels, depth_m, regions, None, CAVITY_SAMPLE_STRIDE_PX)
    a, b, c = region_planes(which, v, u, z, k, depth_jump_m)
    with np.errstate(divide="ignore"):
        residual = np.abs(z - 1.0 / (a[which] * v + b[which] * u + c[which]))
    off = np.bincount(which, residual > CAVITY_RELIEF * depth_jump_m, k)
    return off > 0.5 * np.bincount(which, minlength=k)


def below_their_outlines(
    labels: np.ndarray, depth_m: np.ndarray, regions: np.ndarray, depth_jump_m: float
) -> np.ndarray:
    """(k,) bool: per region of `regions` (k,) (distinct labels of `labels` (H, W) int32), whether it
    is concave as seen from the camera: more than half of its measured pixels at least
    `CONCAVITY_INSET_PX` inside its outline lie farther than the plane of its outline's measured
    pixels (those with another region in their 3 x 3 neighbourhood; `region_planes`) by more than
    `depth_jump_m`, both sampled every `CAVITY_SAMPLE_STRIDE_PX` along rows and columns. `depth_m`
    (H, W) metres, NaN where the sensor measured none; False for a region with fewer than 3 of either."""
    k = len(regions)
    level = labels.astype(np.float32)  # OpenCV's minimum and maximum filters; labels are far below 2 ** 24
    square = np.ones((3, 3), np.uint8)
    outline = cv2.erode(level, square) != cv2.dilate(level, square)
    inset = np.ones((2 * CONCAVITY_INSET_PX + 1,) * 2, np.uint8)
    interior = cv2.erode(level, inset) == cv2.dilate(level, inset)
    which, v, u, z = region_pixels(labels, depth_m, regions, outline, CAVITY_SAMPLE_STRIDE_PX)
    a, b, c = region_planes(which, v, u, z, k, depth_jump_m)
    enough = np.bincount(which, minlength=k) >= 3
    which, v, u, z = region_pixels(labels, depth_m, regions, interior, CAVITY_SAMPLE_STRIDE_PX)
    with np.errstate(divide="ignore", invalid="ignore"):
        farther = z - 1.0 / (a[which] * v + b[which] * u + c[which]) > depth_jump_m
    count = np.bincount(which, minlength=k)
    return enough & (count >= 3) & (np.bincount(which, farther, k) > 0.5 * count)


def inside_of_a_container(
    labels: np.ndarray, depth_m: np.ndarray, boxes: np.ndarray, cavity: int, rim: np.ndarray, depth_jump_m: float
) -> bool:
    """Whether the region `cavity` of `labels` (H, W) int32 is the inside of a container whose rim
    is the regions `rim` (module docstring, step 5): the rim's measured pixels within
    `BAND_RADIUS_PX` of it are nearer than its median depth by more than `depth_jump_m`, the group's
    `solidity` is at least `CAVITY_MIN_SOLIDITY`, and the cavity is not the surface around the group
    seen through a hole: the median distance of its depths from the plane of the measured pixels
    within `BAND_RADIUS_PX` around the group (`inverse_depth_plane`) is more than `depth_jump_m`.
    `depth_m` (H, W) metres, NaN where the sensor measured none; `boxes` (n + 1, 4) the regions'
    `region_boxes`."""
    members = [cavity, *rim.tolist()]
    window = band_window(boxes, members, labels.shape)
    z, labels_near = depth_m[window], labels[window]
    measured, inside = np.isfinite(z), labels_near == cavity
    group = np.isin(labels_near, members)
    rim_beside = beside(inside, group & ~inside, measured)
    cavity_depth = z[inside & measured]
    if not rim_beside.any() or np.median(cavity_depth) - z[rim_beside].mean() <= depth_jump_m:
        return False
    if solidity(group) < CAVITY_MIN_SOLIDITY:
        return False
    around = beside(group, ~group, measured)
    v, u = np.nonzero(inside & measured)
    plane = inverse_depth_plane(*np.nonzero(around), z[around], depth_jump_m)
    return plane is None or np.median(np.abs(cavity_depth - 1.0 / (plane @ [v, u, np.ones_like(v)]))) > depth_jump_m


def band_window(boxes: np.ndarray, members: list[int], shape: tuple[int, int]) -> tuple[slice, slice]:
    """The window (rows, columns) of an image of `shape` (H, W) that holds the regions `members` (their
    `region_boxes` in `boxes` (n + 1, 4)) and every pixel within `BAND_RADIUS_PX` of them."""
    h, w = shape
    top, bottom = max(boxes[members, 0].min() - BAND_RADIUS_PX, 0), min(boxes[members, 1].max() + BAND_RADIUS_PX, h)
    left, right = max(boxes[members, 2].min() - BAND_RADIUS_PX, 0), min(boxes[members, 3].max() + BAND_RADIUS_PX, w)
    return slice(top, bottom), slice(left, right)


def beside(region: np.ndarray, others: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """(h, w) bool: the pixels of `others` (h, w) bool with measured depth (`measured` (h, w) bool)
    within `BAND_RADIUS_PX` of `region` (h, w) bool."""
    return (cv2.dilate(region.view(np.uint8), _BAND_DISC) > 0) & others & measured


def solidity(mask: np.ndarray) -> float:
    """The area of `mask` (h, w) bool, in pixels, over that of the convex hull of its outlines (1 for a
    convex shape); 0 for an empty mask."""
    contours, _ = cv2.findContours(mask.view(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return 0.0
    hull_px = cv2.contourArea(cv2.convexHull(np.concatenate(contours)))
    return float(np.count_nonzero(mask) / max(hull_px, 1.0))


def inverse_depth_plane(v: np.ndarray, u: np.ndarray, z: np.ndarray, depth_jump_m: float) -> np.ndarray | None:
    """(3,) coefficients (a, b, c) of the plane 1 / depth = a v + b u + c (a plane's inverse depth is
    affine in the pixel coordinates) fitted to pixels (v, u) (m,) of depths `z` (m,) metres by least
    squares, then again to the pixels within `depth_jump_m` of the first fit (the surroundings of a
    group may include other objects, an outline mixed pixels); None with fewer than 3 pixels."""
    points = np.column_stack([v, u, np.ones_like(v)]).astype(np.float64)
    inlier = np.ones(len(z), dtype=bool)
    for _ in range(2):
        if inlier.sum() < 3:
            return None
        plane = np.linalg.lstsq(points[inlier], 1.0 / z[inlier], rcond=None)[0]
        inlier = np.abs(z - 1.0 / (points @ plane)) <= depth_jump_m
    return plane


BoxedMask = tuple[
    np.ndarray, tuple[int, int, int, int], int
]  # a mask within its box (top, bottom, left, right; end exclusive), its area


def mask_stability(boxed: BoxedMask, other: np.ndarray, other_areas: np.ndarray) -> float:
    """IoU of a boxed mask with the region of the label image `other` (H, W) holding most of its
    pixels; `other_areas` are the areas of `other`'s labels, pixels."""
    mask, (top, bottom, left, right), area = boxed
    inside = np.bincount(other[top:bottom, left:right][mask])
    best = int(np.argmax(inside))
    return float(inside[best] / (area + other_areas[best] - inside[best]))


def spanning_boxes(owner: np.ndarray, parts: np.ndarray, n: int, shape: tuple[int, int]) -> np.ndarray:
    """(n, 4) boxes (top, bottom, left, right; end exclusive) of n labels in an image of `shape`
    (H, W), each spanning the boxes `parts` (m, 4) that `owner` (m,) gives it; a label given
    none has the empty box (H, 0, W, 0)."""
    h, w = shape
    boxes = np.tile([h, 0, w, 0], (n, 1))
    for column, at in zip(range(4), (np.minimum.at, np.maximum.at, np.minimum.at, np.maximum.at)):
        at(boxes[:, column], owner, parts[:, column])
    return boxes


def region_boxes(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per label of `labels` (H, W) int32: its box (n + 1, 4) as (top, bottom, left, right), end
    exclusive (an absent label's box is empty), and its area (n + 1,) in pixels."""
    n = int(labels.max()) + 1
    h, w = labels.shape
    starts = np.ones((h, w), dtype=bool)  # the first pixel of each run of one label along a row
    starts[:, 1:] = labels[:, 1:] != labels[:, :-1]
    start = np.flatnonzero(starts)
    end = np.append(start[1:], h * w)  # exclusive; a row's last run ends where the next row starts
    label, row = labels.ravel()[start], start // w
    runs = np.column_stack([row, row + 1, start - row * w, end - row * w])  # each run's box
    return spanning_boxes(label, runs, n, (h, w)), np.bincount(labels.ravel(), minlength=n)


def joined_boxes(graph: RegionGraph, lookup: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The `region_boxes` of `lookup[graph.labels]` (a level with its fragments joined; `lookup` (n + 1,)
    its `fragment_hosts`) from those of `graph`, per label of `graph`: each region's box spans its
    fragments' boxes, its area adds theirs up, and a joined fragment's box is empty (its area 0)."""
    boxes = spanning_boxes(lookup, graph.boxes, len(lookup), graph.labels.shape)
    return boxes, np.bincount(lookup, weights=graph.area, minlength=len(lookup)).astype(graph.area.dtype)


def window_iou(a: BoxedMask, b: BoxedMask) -> float:
    """IoU of two boxed masks, their intersection counted in the boxes' intersection only."""
    (mask_a, (t_a, b_a, l_a, r_a), area_a), (mask_b, (t_b, b_b, l_b, r_b), area_b) = a, b
    top, bottom, left, right = max(t_a, t_b), min(b_a, b_b), max(l_a, l_b), min(r_a, r_b)
    if top >= bottom or left >= right:
        return 0.0
    in_a = mask_a[top - t_a : bottom - t_a, left - l_a : right - l_a]
    in_b = mask_b[top - t_b : bottom - t_b, left - l_b : right - l_b]
    intersection = int(np.count_nonzero(in_a & in_b))
    return intersection / (area_a + area_b - intersection)


def near_duplicate(
    boxed: BoxedMask, kept: list[BoxedMask], kept_boxes: np.ndarray, kept_areas: np.ndarray, iou_threshold: float
) -> bool:
    """Whether a boxed mask's IoU with one of `kept` (their boxes (n, 4) top, bottom, left, right and
    areas (n,), pixels, as arrays) is above `iou_threshold`. Only the masks whose IoU can be are
    compared: the IoU grows with the intersection, which is at most the boxes' intersection and
    the smaller area (pixels)."""
    if not kept:
        return False
    (top, bottom, left, right), area = boxed[1:]
    (t, b, l, r), areas = kept_boxes.T, kept_areas
    rows = np.maximum(np.minimum(b, bottom) - np.maximum(t, top), 0)
    columns = np.maximum(np.minimum(r, right) - np.maximum(l, left), 0)
    bound = np.minimum(np.minimum(rows * columns, areas), area)
    possible = np.flatnonzero(bound / (area + areas - bound) > iou_threshold)
    return any(window_iou(boxed, kept[i]) > iou_threshold for i in possible)


def member_lookup(count: int, members: list[int]) -> np.ndarray:
    """(count,) bool, True at `members`: indexed by a label image, whether each pixel's label is one
    of them (one gather, where `np.isin` compares every pixel with every member)."""
    lookup = np.zeros(count, dtype=bool)
    lookup[members] = True
    return lookup


def union_record(boxed: BoxedMask, strength: np.ndarray, stability: float) -> MaskRecord:
    """The record of an occluded-part or cavity union (boxed), the whole image (H, W) being `strength`'s
    (`outline_strength`); the boundary quality and interior point are computed in its box,
    2 px wider, the same as on the whole image."""
    h, w = strength.shape
    mask, (top, bottom, left, right), _ = boxed
    wide = max(top - 2, 0), min(bottom + 2, h), max(left - 2, 0), min(right + 2, w)
    crop = np.zeros((wide[1] - wide[0], wide[3] - wide[2]), dtype=bool)
    crop[top - wide[0] : bottom - wide[0], left - wide[2] : right - wide[2]] = mask
    quality = float(boundary_quality(crop.view(np.uint8), strength[wide[0] : wide[1], wide[2] : wide[3]])[1])
    x, y = interior_point(crop, outline_distance(crop.view(np.uint8)))
    return make_boxed_record(
        mask, (top, left), (h, w), quality, stability, [[x + wide[2], y + wide[0]]], [0, 0, w, h], BACKEND
    )


def level_unions(
    graph: RegionGraph, depth_m: np.ndarray, depth_jump_m: float, area_range_px: tuple[float, float]
) -> list[tuple[int, tuple[int, ...], bool]]:
    """The unions of one level's regions (`graph`; module docstring, steps 4 and 5), each as (pass,
    group, container): pass 0 the `occluded_part_pairs` and `cavity_groups`, pass 1 the
    `front_wall_pairs` (de-duplicated after every other union); `container` for the cavity groups
    and front-wall pairs. `depth_m` (H, W) metres, NaN where none."""
    cavities = cavity_groups(graph, depth_m, depth_jump_m, *area_range_px)
    occluded = occluded_part_pairs(graph, depth_jump_m, *area_range_px)
    front_walls = front_wall_pairs(graph, depth_m, depth_jump_m, *area_range_px, {group[0] for group in cavities})
    return (
        [(0, group, False) for group in occluded]
        + [(0, group, True) for group in cavities]
        + [(1, pair, True) for pair in front_walls]
    )


def union_stability(
    boxed: BoxedMask, next_level: np.ndarray, next_areas: np.ndarray, next_unions: list[BoxedMask]
) -> float:
    """The `stability_score` of a union (boxed) of one level (module docstring, steps 4 and 5): the
    larger of its `mask_stability` with the next level's labels `next_level` (H, W) (their areas
    `next_areas`, pixels) and its IoU with the unions of the next level it may be found again as,
    `next_unions` (for a container union the next level's container unions; none for an
    occluded-part union)."""
    return max([mask_stability(boxed, next_level, next_areas)] + [window_iou(boxed, other) for other in next_unions])


def union_records(
    cut: list[RegionGraph],
    hosts: list[np.ndarray],
    levels: list[np.ndarray],
    regions: list[tuple[np.ndarray, np.ndarray]],
    strength: np.ndarray,
    depth_m: np.ndarray,
    cfg: GeometricConfig,
    area_range_px: tuple[float, float],
) -> list[MaskRecord]:
    """The records of the occluded-part and cavity unions of every level (module docstring, steps
    4 and 5): found among the regions of `cut` (each level's regions as the threshold cuts them),
    each union's mask its regions and the fragments they hold (`hosts`, each level's
    `fragment_hosts`); `levels` are the levels' labels with the fragments joined and `regions`
    their `region_boxes` (for the stability), `strength` the frame's `outline_strength`, `depth_m`
    the measured depth (NaN where none)."""
    found = on_threads(lambda graph: level_unions(graph, depth_m, cfg.depth_jump_m, area_range_px), cut)
    groups = [(order, k, group, container) for k, unions in enumerate(found) for order, group, container in unions]
    held = [{} for _ in cut]  # per level: region -> the fragments it holds
    for k, lookup in enumerate(hosts):
        for fragment in np.flatnonzero(lookup != np.arange(len(lookup))).tolist():
            held[k].setdefault(int(lookup[fragment]), []).append(fragment)
    unions = []  # (level, container, boxed mask), in de-duplication order
    for _, k, group, container in sorted(groups, key=lambda entry: entry[:2]):
        labels, boxes, areas = cut[k].labels, cut[k].boxes, cut[k].area
        members = sorted({*group, *(fragment for region in group for fragment in held[k].get(region, ()))})
        top, left = boxes[members, 0].min(), boxes[members, 2].min()
        bottom, right = boxes[members, 1].max(), boxes[members, 3].max()
        unions.append(
            (
                k,
                container,
                (
                    member_lookup(len(areas), members)[labels[top:bottom, left:right]],
                    (top, bottom, left, right),
                    int(areas[members].sum()),
                ),
            )
        )
    containers = [[boxed for level, container, boxed in unions if level == k and container] for k in range(len(cut))]
    records, kept = [], []
    kept_boxes, kept_areas = np.zeros((len(unions), 4), dtype=np.int64), np.zeros(len(unions), dtype=np.int64)
    for k, container, boxed in unions:
        n = len(kept)
        if near_duplicate(boxed, kept, kept_boxes[:n], kept_areas[:n], cfg.nms_iou):
            continue
        kept.append(boxed)
        kept_boxes[n], kept_areas[n] = boxed[1], boxed[2]
        s = stability_level(len(levels), k)
        records.append(
            union_record(
                boxed, strength, union_stability(boxed, levels[s], regions[s][1], containers[s] if container else [])
            )
        )
    return records


def region_records(
    levels: list[np.ndarray], regions: list[tuple[np.ndarray, np.ndarray]], kept: list[Candidate]
) -> list[MaskRecord]:
    """The records of the regions `kept` (of `levels` (H, W) int32 with their `region_boxes`
    `regions`), each made in its box."""
    h, w = levels[0].shape
    distances = {k: outline_distance(levels[k].astype(np.float32)) for k in {c.level for c in kept}}
    records = []
    for c in kept:
        top, bottom, left, right = regions[c.level][0][c.label]
        crop = levels[c.level][top:bottom, left:right] == c.label
        x, y = interior_point(crop, distances[c.level][top:bottom, left:right])
        records.append(
            make_boxed_record(
                crop,
                (top, left),
                (h, w),
                c.predicted_iou,
                c.stability_score,
                [[x + left, y + top]],
                [0, 0, w, h],
                BACKEND,
            )
        )
    return records


def working_frame(frame: Frame, max_pixels: int) -> Frame:
    """The frame the proposer works on (module docstring): `frame` itself when it has at most
    `max_pixels` pixels, else resampled to about `max_pixels` at its aspect ratio: the colour
    averaged over each new pixel's area, the depth over the measured pixels in it (missing where
    fewer than half of them are measured), the intrinsics scaled to match (pixel centres map onto
    pixel centres), without ground truth."""
    h, w = frame.shape
    if h * w <= max_pixels:
        return frame
    scale = math.sqrt(max_pixels / (h * w))
    width, height = max(round(w * scale), 1), max(round(h * scale), 1)
    sx, sy = width / w, height / h
    measured = np.isfinite(frame.depth_m) & (frame.depth_m > 0)
    depth_sum = cv2.resize(
        np.where(measured, frame.depth_m, 0).astype(np.float32), (width, height), interpolation=cv2.INTER_AREA
    )
    share = cv2.resize(measured.astype(np.float32), (width, height), interpolation=cv2.INTER_AREA)
    depth = np.full(share.shape, np.nan, np.float32)
    np.divide(depth_sum, share, out=depth, where=share >= 0.5)
    k = frame.intrinsics
    intrinsics = Intrinsics(width, height, k.fx * sx, k.fy * sy, (k.cx + 0.5) * sx - 0.5, (k.cy + 0.5) * sy - 0.5)
    rgb = cv2.resize(frame.rgb, (width, height), interpolation=cv2.INTER_AREA)
    return replace(
        frame, rgb=rgb, depth_m=depth, intrinsics=intrinsics, instances=None, depth_gt_m=None, ground_truth_defined=None
    )


class GeometricProposer:
    """Weight-free RGB-D mask proposals with SAM's record schema (see the module docstring)."""

    backend = BACKEND

    def __init__(self, cfg: GeometricConfig) -> None:
        self.cfg = cfg

    def propose(self, frame: Frame) -> list[MaskRecord]:
        working = working_frame(frame, self.cfg.max_pixels)
        records = self.propose_at_working_resolution(working)
        return records if working is frame else [upsampled_record(r, frame.shape) for r in records]

    def propose_at_working_resolution(self, frame: Frame) -> list[MaskRecord]:
        """The records of a frame of at most about `max_pixels` pixels (module docstring)."""
        cfg = self.cfg
        h, w = frame.shape
        smooth_rgb = cv2.GaussianBlur(frame.rgb, (0, 0), COLOR_BLUR_PX)
        depth = colour_guided_depth(frame.depth_m, smooth_rgb, cfg.depth_jump_m)
        edges = edge_map(frame, depth, cfg)
        strength = outline_strength(edges)
        measured = np.isfinite(frame.depth_m) & (frame.depth_m > 0)  # the sensor's own depth, not inpainted
        seeds = seed_pixels(frame.depth_m, measured, depth, cfg.depth_jump_m)
        measured_depth = np.where(measured, frame.depth_m, np.nan)
        min_area, max_area = cfg.min_area_fraction * h * w, cfg.max_area_fraction * h * w

        def level(
            components: tuple[np.ndarray, np.ndarray],
        ) -> tuple[RegionGraph, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
            """The level's regions as its threshold cuts them (`components`, its `interior_components`),
            their `fragment_hosts`, and the level's labels with the fragments joined and their `region_boxes`."""
            graph = region_graph(
                regions_below(components, smooth_rgb, depth, measured, cfg.depth_jump_m), measured_depth
            )
            lookup = fragment_hosts(graph, min_area, measured_depth, cfg.depth_jump_m)
            return graph, lookup, lookup[graph.labels], joined_boxes(graph, lookup)

        components = on_threads(
            lambda threshold: interior_components(edges, threshold, cfg.min_region_px, seeds), sorted(cfg.thresholds)
        )
        kept = components[levels_above_noise(components) :]
        cut, hosts, levels, regions = map(list, zip(*on_threads(level, kept)))
        overlaps = level_overlaps(levels)
        stabilities = stability_scores(overlaps, len(levels))
        candidates = []
        for k, (labels, (_, areas)) in enumerate(zip(levels, regions)):
            quality = boundary_quality(labels, strength)
            for label in np.nonzero((areas >= min_area) & (areas <= max_area))[0]:
                if label == 0:
                    continue
                candidates.append(
                    Candidate(k, int(label), int(areas[label]), float(quality[label]), float(stabilities[k][label]))
                )
        records = region_records(levels, regions, non_max_suppression(candidates, overlaps, cfg.nms_iou))
        if np.isfinite(depth).all():
            records += union_records(cut, hosts, levels, regions, strength, measured_depth, cfg, (min_area, max_area))
        return records
