"""How a mask's surroundings lie in depth: the occlusion and separation terms (beyond the thesis).

Both compare, along the mask's outline, the depth just outside the mask with the mask's own
depth just inside it. Definitions (depth in metres along the optical axis, pixels of the
image the mask lives in):

- *Ring*: the pixels outside the mask within `RING_PX` of it (a square neighbourhood:
  a dilation by a `(2*RING_PX + 1)` square), inside the image, with valid depth. All of
  this is measured on the pixels of even row and column (`SAMPLE_STRIDE_PX`).
- *Inner reference* of a ring pixel: the mean valid depth of the mask's *inner band* (mask
  pixels within `INNER_BAND_PX` of its outline) in the `(2*REFERENCE_HALF_WIDTH_PX + 1)`
  square around the ring pixel, so each stretch of the outline is compared with the part
  of the mask beside it (a tilted object is compared with its own near edge).
- *Depth step* of a ring pixel: its depth minus its inner reference. Positive: the
  surroundings lie farther from the camera than the mask (the object stands out); negative:
  something nearer borders the mask. Ring pixels without an inner reference (no valid
  depth in the band beside them) are left out.
- *Noise-aware margin* at depth z: `max(2 mm, 3 * sigma(z))` with a structured-light
  sensor's depth noise `sigma(z) = 1.5 mm * (z / 1 m)^2`; 4.5 mm at 1 m.

`occlusion_score`: the fraction of ring pixels whose step is below minus the margin (the
outline borders something nearer). 0 for an object lying free on top, near 1 for an
object under another or a patch of floor between walls.

`separation_score`: `1 - mean(clip(step / 2 cm, 0, 1))` over the ring: 0 when the
surroundings lie at least 2 cm (the thesis's depth-spread normaliser) below the mask all
around, 1 when the mask is flush with (or under) what surrounds it: a part of a larger
surface, or an object touching a neighbour at the same height all around.

Lower is better for both, as for the thesis's terms. A mask without any ring pixel with a
step (it covers the image, or everything around it lacks depth) gets occlusion 0 (nothing
nearer was seen) and separation 1 (no step was seen).
"""

import cv2
import numpy as np

RING_PX = 8  # the ring reaches this far outside the mask (past the depth dropout at edges)
INNER_BAND_PX = 4  # the inner band: mask pixels this close to the outline
REFERENCE_HALF_WIDTH_PX = RING_PX + INNER_BAND_PX  # a ring pixel's reference window reaches the band
SURROUNDINGS_PAD_PX = RING_PX + REFERENCE_HALF_WIDTH_PX  # crop padding that holds the ring and its references
SAMPLE_STRIDE_PX = 2  # measured on every second pixel of every second row (even image coordinates)
NOISE_SIGMA_AT_1M_M = 0.0015  # sigma(z) = 1.5 mm * (z / 1 m)^2
MIN_MARGIN_M = 0.002
SEPARATION_NORMALISER_M = 0.02  # a step of 2 cm or more is full separation


def occlusion_margin_m(depth_m: np.ndarray) -> np.ndarray:
    """The noise-aware margin `max(2 mm, 3 * 1.5 mm * z^2)` (metres) at depths `depth_m` (metres)."""
    return np.maximum(MIN_MARGIN_M, 3 * NOISE_SIGMA_AT_1M_M * np.asarray(depth_m, dtype=np.float64) ** 2)


def depth_or_zero(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) float32 metres with 0 where there is no valid depth (NaN or <= 0): the form
    `outline_depth_steps` reads, made once per frame."""
    depth = np.nan_to_num(np.asarray(depth_m, dtype=np.float32), nan=0.0)
    return np.where(depth > 0, depth, np.float32(0))


def outline_depth_steps(mask_u8: np.ndarray, depth_or_zero_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(steps, references) in metres, one per ring sample with an inner reference (module docstring).

    `mask_u8` (h, w) uint8 0/1 and `depth_or_zero_m` (h, w) float32 metres, 0 = no depth
    (`depth_or_zero`), cover the same window of the image, which starts at even image
    coordinates; pixels outside the window are outside the image. Every SAMPLE_STRIDE_PX-th
    pixel of every SAMPLE_STRIDE_PX-th row is a sample, and the ring, band and reference
    widths count samples (`RING_PX / SAMPLE_STRIDE_PX`, ...): a quarter of the work, the same
    reach in pixels.
    """
    stride = SAMPLE_STRIDE_PX
    mask, depth = (
        np.ascontiguousarray(mask_u8[::stride, ::stride]),
        np.ascontiguousarray(depth_or_zero_m[::stride, ::stride]),
    )
    ring = (cv2.dilate(mask, np.ones((2 * RING_PX // stride + 1,) * 2, np.uint8)) > mask) & (depth > 0)
    band = mask - cv2.erode(mask, np.ones((2 * INNER_BAND_PX // stride + 1,) * 2, np.uint8))
    band_depth = band * depth
    size = (2 * REFERENCE_HALF_WIDTH_PX // stride + 1,) * 2
    depth_sum = cv2.boxFilter(band_depth, -1, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
    count = cv2.boxFilter(
        (band_depth > 0).view(np.uint8),
        cv2.CV_16U,
        size,
        normalize=False,  # < 2**16: no overflow
        borderType=cv2.BORDER_CONSTANT,
    )
    ring &= count > 0
    references = depth_sum[ring] / count[ring]
    return (depth[ring] - references).astype(np.float64), references.astype(np.float64)


def occlusion_score(steps_m: np.ndarray, references_m: np.ndarray) -> float:
    """Fraction of the ring bordering something nearer than the mask by more than the margin; 0 without ring."""
    return float(np.mean(steps_m < -occlusion_margin_m(references_m))) if steps_m.size else 0.0


def separation_score(steps_m: np.ndarray) -> float:
    """`1 - mean(clip(step / 2 cm, 0, 1))` over the ring; 1 without ring."""
    return 1.0 - float(np.mean(np.clip(steps_m / SEPARATION_NORMALISER_M, 0.0, 1.0))) if steps_m.size else 1.0
