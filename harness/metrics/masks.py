"""Pixel masks from a reference's AOVs, to report errors separately where shading models differ most.

Object ids: the ``object_id`` AOV holds a non-negative integer per pixel, 0 for background. It must not
average samples: render it with one sample per pixel and a box filter. Averaging several samples (or a filter
that blends neighbours) makes edge pixels fractional, which :func:`object_ids` rejects rather than guess, or
worse, integral but wrong (the mean of ids 0 and 2 is 1). All masks are boolean ``(H, W)`` arrays.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

import numba as nb
import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares

from harness import kernel_cache, threads
from harness.imageio import aov
from harness.metrics._core import luminance
from harness.registry import MASK_NAMES, TERMS

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

#: Default relative drop of direct light below which a pixel counts as unshadowed; it absorbs float32
#: rounding of two renders that differ only in shadow rays.
SHADOW_REL_TOL = 1e-3


def object_ids(object_id: np.ndarray) -> np.ndarray:
    """The ``object_id`` AOV as an int64 ``(H, W)`` array.

    Raises
    ------
    ValueError
        If it is not 2-D, or has negative, non-finite or fractional values.
    """
    ids = np.asarray(object_id)
    if ids.ndim != 2:
        raise ValueError(f"object_id must be an (H, W) array, got shape {ids.shape}")
    if np.issubdtype(ids.dtype, np.integer):
        bad = np.count_nonzero(ids < 0)
    else:
        bad = np.count_nonzero(~np.isfinite(ids) | (ids < 0) | (ids != np.round(ids)))
    if bad:
        raise ValueError(
            f"object_id has {bad} pixels that are not non-negative integers; render it with 1 spp and a box filter"
        )
    return ids.astype(np.int64)


def object_mask(object_id: np.ndarray, ids: int | Iterable[int]) -> np.ndarray:
    """Pixels showing one of the objects ``ids``."""
    wanted = np.asarray([ids] if np.isscalar(ids) else list(ids), dtype=np.int64)
    return np.isin(object_ids(object_id), wanted)


def covered(object_id: np.ndarray) -> np.ndarray:
    """Pixels showing any object (``object_id > 0``)."""
    return object_ids(object_id) > 0


def background(object_id: np.ndarray) -> np.ndarray:
    """Pixels showing no object (``object_id == 0``)."""
    return object_ids(object_id) == 0


def silhouette_band(object_id: np.ndarray, *, radius: int = 1) -> np.ndarray:
    """Pixels whose ``(2 radius + 1)``-square neighbourhood holds more than one id (background included).

    With the default ``radius=1`` (3x3) the band is two pixels wide across a horizontal or vertical edge (the
    last pixel on each side). At the image border the neighbourhood is clipped to the image.
    """
    if not (isinstance(radius, int | np.integer) and radius >= 1):
        raise ValueError(f"radius must be a positive integer, got {radius!r}")
    ids = object_ids(object_id)
    size = 2 * radius + 1
    # Edge replication ("nearest") clips the window: replicated pixels add no new id.
    largest = ndimage.maximum_filter(ids, size=size, mode="nearest")
    smallest = ndimage.minimum_filter(ids, size=size, mode="nearest")
    return largest != smallest


#: How many times the depth change a continuous surface makes between neighbouring pixels a step must exceed
#: to count as a self-occlusion edge: the slope changes between the two samples (at a sphere's limb the step
#: from the last pixel to the next is 1.3 times what the inner one's slope gives).
SELF_OCCLUSION_FACTOR = 2.0
_LARGEST = float(np.finfo(np.float64).max)

#: The neighbours each pixel is paired with (the others pair with it): right, down and the two diagonals.
_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))


#: The most pixels :func:`_eye` fits the camera's position to.
EYE_FIT_PIXELS = 4096


def _eye(position: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The point every camera ray starts from: least squares of ``|position - eye| = depth`` over the pixels.

    Started from the linear solution of ``|x|^2 - depth^2 = 2 x.eye - |eye|^2``, which points on one sphere
    leave underdetermined. Three unknowns: at most :data:`EYE_FIT_PIXELS` pixels, evenly spaced, determine them
    (a 1920x1080 render's every pixel took seconds for the same point).
    """
    stride = max(1, len(position) // EYE_FIT_PIXELS)
    position, depth = position[::stride], depth[::stride]
    design = np.concatenate([2.0 * position, -np.ones((len(position), 1))], axis=1)
    linear, *_ = np.linalg.lstsq(design, (position**2).sum(axis=1) - depth**2, rcond=None)
    return least_squares(lambda eye: np.linalg.norm(position - eye, axis=1) - depth, linear[:3]).x


# The per-pixel work of self_occlusion_band, in numba kernels: in NumPy it made some thirty (H, W, 3) float64
# temporaries (1.4 s and 400 MB at 1920x1080). Every value is computed with the same float64 operations in the
# same order as the NumPy formulation did (np.cross, np.linalg.norm, np.nan_to_num, np.clip), so the masks are
# the same bit for bit.
@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _tangent(ids, depth, position, y, x, dy, dx):
    """The position difference to the neighbour along ``(dy, dx)`` (after) or against it (before) of the same
    object with the smaller depth change; NaN where the image ends."""
    height, width = ids.shape
    ya, xa, yb, xb = y + dy, x + dx, y - dy, x - dx
    forward_change, backward_change = np.inf, np.inf
    if ya < height and xa < width and ids[ya, xa] == ids[y, x]:
        forward_change = abs(depth[ya, xa] - depth[y, x])
    if yb >= 0 and xb >= 0 and ids[yb, xb] == ids[y, x]:
        backward_change = abs(depth[y, x] - depth[yb, xb])
    if forward_change <= backward_change:
        if ya < height and xa < width:
            return (position[ya, xa, 0] - position[y, x, 0], position[ya, xa, 1] - position[y, x, 1],
                    position[ya, xa, 2] - position[y, x, 2])
    elif yb >= 0 and xb >= 0:
        return (position[y, x, 0] - position[yb, xb, 0], position[y, x, 1] - position[yb, xb, 1],
                position[y, x, 2] - position[yb, xb, 2])
    return np.nan, np.nan, np.nan


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _finite(v):
    """np.nan_to_num of one value."""
    if np.isnan(v):
        return 0.0
    if np.isinf(v):
        return _LARGEST if v > 0 else -_LARGEST
    return v


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _rays_and_slopes(start, stop, ids, depth, position, eye, rays, slopes):
    """Unit rays from ``eye`` and the tangent of the angle between each ray and its pixel's geometric normal."""
    height, width = ids.shape
    for y in range(start, stop):
        for x in range(width):
            r0, r1, r2 = position[y, x, 0] - eye[0], position[y, x, 1] - eye[1], position[y, x, 2] - eye[2]
            length = max(np.sqrt(r0 * r0 + r1 * r1 + r2 * r2), 1e-300)
            r0, r1, r2 = r0 / length, r1 / length, r2 / length
            rays[y, x, 0], rays[y, x, 1], rays[y, x, 2] = r0, r1, r2
            a0, a1, a2 = _tangent(ids, depth, position, y, x, 0, 1)
            b0, b1, b2 = _tangent(ids, depth, position, y, x, 1, 0)
            n0, n1, n2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
            norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            n0, n1, n2 = _finite(n0 / norm), _finite(n1 / norm), _finite(n2 / norm)
            cosine = min(max(abs(n0 * r0 + n1 * r1 + n2 * r2), 1e-12), 1.0)
            slopes[y, x] = np.sqrt(1.0 - cosine**2) / cosine


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _is_step(ids, depth, rays, slopes, y0, x0, y1, x1):
    """Whether the pair (pixel 0, pixel 1) is a depth step of one object (self_occlusion_band's bound)."""
    if ids[y0, x0] != ids[y1, x1] or ids[y0, x0] <= 0:
        return False
    dot = rays[y0, x0, 0] * rays[y1, x1, 0] + rays[y0, x0, 1] * rays[y1, x1, 1] + rays[y0, x0, 2] * rays[y1, x1, 2]
    footprint = np.arccos(min(max(dot, -1.0), 1.0)) * (depth[y0, x0] + depth[y1, x1]) / 2
    slope = slopes[y1, x1] if depth[y1, x1] > depth[y0, x0] else slopes[y0, x0]
    bound = SELF_OCCLUSION_FACTOR * footprint * (slope + 1.0)
    return abs(depth[y1, x1] - depth[y0, x0]) > bound


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _steps(start, stop, ids, depth, rays, slopes, steps):
    """Both pixels of every step pair: each pixel looks at its pairs with its 8 neighbours, taken in the order
    of :data:`_NEIGHBOURS` (the pixel first for those, the neighbour first for their opposites)."""
    height, width = ids.shape
    for y in range(start, stop):
        for x in range(width):
            found = False
            for dy, dx in _NEIGHBOURS:
                if 0 <= y + dy < height and 0 <= x + dx < width:
                    found = found or _is_step(ids, depth, rays, slopes, y, x, y + dy, x + dx)
                if 0 <= y - dy < height and 0 <= x - dx < width:
                    found = found or _is_step(ids, depth, rays, slopes, y - dy, x - dx, y, x)
            steps[y, x] = found


def self_occlusion_band(object_id: np.ndarray, depth: np.ndarray, position: np.ndarray, *,
                        radius: int = 1) -> np.ndarray:
    """Pixels on a depth step of one object's own geometry (a spout in front of its body, a lid's rim), where
    visibility, not shading, decides what a pixel shows.

    Error model: neighbouring pixels' rays are ``delta`` apart (the eye fitted to ``position`` and ``depth``),
    so their hit points are ``footprint = delta * depth`` apart across the ray; a continuous surface seen at
    angle ``a`` to the ray (its normal from the positions) changes the depth by ``footprint * tan(a)`` there,
    plus curvature and rounding, less than another ``footprint``. A pair of pixels of one object is a step
    when its depth difference exceeds :data:`SELF_OCCLUSION_FACTOR` ``* footprint * (tan(a) + 1)``, ``a``
    taken at the deeper pixel: a surface reaching it arrives with its slope, while the nearer one of an
    occlusion edge is the occluder's limb, grazing by construction, whose slope would excuse any step.
    No pair on the canonical spheres, cylinder and floors (analytic and meshed) reaches even one times the
    bound; on the teapot the band follows the lid's rim, the spout and the handle where the body hides it.
    A sliver of surface one pixel wide between two steps (parts of the lid's rim) has no normal of its own
    and may be missed.

    The band is both pixels of every step pair (8-neighbours) with ``radius=1``, dilated by ``radius - 1``:
    as :func:`silhouette_band`, two pixels wide across a straight step, four with ``radius=2``.

    ``depth`` is the camera ray's length to the hit (the references' ``depth``), ``position`` the ``(H, W,
    3)`` world hit point; both are read only where ``object_id > 0``.
    """
    if not (isinstance(radius, int | np.integer) and radius >= 1):
        raise ValueError(f"radius must be a positive integer, got {radius!r}")
    ids = object_ids(object_id)
    depth, position = (np.ascontiguousarray(x, np.float64) for x in (depth, position))
    if depth.shape != ids.shape or position.shape != (*ids.shape, 3):
        raise ValueError(f"depth {depth.shape} and position {position.shape} must match object_id {ids.shape}")
    steps = np.zeros(ids.shape, dtype=bool)
    hit = ids > 0
    if np.count_nonzero(hit) < 4:
        return steps
    rays, slopes = np.empty(position.shape), np.empty(ids.shape)
    threads.run(_rays_and_slopes, len(ids), ids, depth, position, _eye(position[hit], depth[hit]), rays, slopes)
    threads.run(_steps, len(ids), ids, depth, rays, slopes, steps)
    if radius > 1:
        steps = ndimage.binary_dilation(steps, structure=np.ones((2 * radius - 1,) * 2, dtype=bool))
    return steps


def interior(object_id: np.ndarray, *, radius: int = 1, depth: np.ndarray | None = None,
             position: np.ndarray | None = None) -> np.ndarray:
    """Covered pixels outside the silhouette band, and outside the self-occlusion band where ``depth`` and
    ``position`` are given: smooth shading, no coverage decided by an edge."""
    inside = covered(object_id) & ~silhouette_band(object_id, radius=radius)
    if depth is not None and position is not None:
        inside &= ~self_occlusion_band(object_id, depth, position, radius=radius)
    return inside


def shadowed(direct_lit: np.ndarray, direct_unoccluded: np.ndarray, *, rel_tol: float = SHADOW_REL_TOL) -> np.ndarray:
    """Pixels where some light is blocked: the direct light of a render with shadows falls below the same
    render without shadow rays.

    A pixel is shadowed when ``L(direct_lit) < (1 - rel_tol) * L(direct_unoccluded)``, with ``L`` luminance
    and "direct" the diffuse + specular terms (ambient light is never shadowed). This marks partial shadows
    (one of several lights blocked, penumbrae) and leaves out pixels that face away from every light, where
    both are 0.

    Parameters
    ----------
    direct_lit, direct_unoccluded : ndarray
        ``(H, W)`` or ``(H, W, 3)`` direct light of the render with shadows and of the one without.
    rel_tol : float
        Relative drop that counts as blocked, in [0, 1).

    Raises
    ------
    ValueError
        If the shapes differ or ``rel_tol`` is outside [0, 1).
    """
    if not 0.0 <= rel_tol < 1.0:
        raise ValueError(f"rel_tol must lie in [0, 1), got {rel_tol}")
    lit, unoccluded = luminance(direct_lit), luminance(direct_unoccluded)
    if lit.shape != unoccluded.shape:
        raise ValueError(f"direct_lit is {lit.shape} pixels but direct_unoccluded is {unoccluded.shape}")
    return lit < (1.0 - rel_tol) * unoccluded


def highlight(specular: np.ndarray, diffuse: np.ndarray, ambient: np.ndarray) -> np.ndarray:
    """Pixels where the specular term dominates: ``L(specular) > L(diffuse) + L(ambient)`` (``L``: luminance).

    Raises
    ------
    ValueError
        If the shapes differ.
    """
    terms = [luminance(term) for term in (specular, diffuse, ambient)]
    if len({term.shape for term in terms}) != 1:
        raise ValueError(f"specular, diffuse and ambient differ in shape: {[term.shape for term in terms]}")
    spec, diff, amb = terms
    return spec > diff + amb


def _direct(aovs: Mapping[str, np.ndarray]) -> np.ndarray:
    return luminance(aov(aovs, "diffuse")) + luminance(aov(aovs, "specular"))


def _has(aovs: Mapping[str, np.ndarray], *names: str) -> bool:
    try:
        for name in names:
            aov(aovs, name)
    except KeyError:
        return False
    return True


# MASK_NAMES (harness.registry): the names standard_masks may return (object_<id> for each object id), and
# all, the whole image, which harness.metrics.compare always reports; shadow, shadow_<k> and lit come from
# per-light shadow AOVs (harness.validate.shadows), clipped from a display-referred judge (validate.display).


def is_mask_name(name: str) -> bool:
    """Whether ``name`` is one of :data:`MASK_NAMES` (``object_<id>`` for any id >= 1, ``shadow_<k>`` for any
    light k >= 0)."""
    if name in MASK_NAMES:
        return name not in ("object_<id>", "shadow_<k>")
    return re.fullmatch(r"object_[1-9][0-9]*|shadow_(0|[1-9][0-9]*)", name) is not None


def shadow_lights(aovs: Mapping[str, np.ndarray]) -> list[int]:
    """The lights k that have a per-light shadow AOV ``shadow.<k>``, in order."""
    return sorted(int(name[len("shadow."):]) for name in aovs if re.fullmatch(r"shadow\.[0-9]+", name))


def standard_masks(
    aovs: Mapping[str, np.ndarray], *, unoccluded_aovs: Mapping[str, np.ndarray] | None = None
) -> dict[str, np.ndarray]:
    """Every mask the AOVs allow.

    - with ``object_id``: ``covered``, ``background``, ``silhouette_band``, ``interior`` and ``object_<id>``
      for each id > 0 present; with ``depth`` and ``position`` too: ``self_occlusion_band``, which
      ``interior`` then excludes;
    - with ``ambient``, ``diffuse``, ``specular``: ``highlight``;
    - with per-light shadow AOVs ``shadow.<k>`` (and ``object_id``): ``shadow_<k>``, ``shadow`` (any light
      blocked) and ``lit`` (covered, in no shadow, not ``shadow_uncertain``);
    - with ``unoccluded_aovs`` (the AOVs of the same view rendered without shadow rays; both need
      ``diffuse`` and ``specular``): ``shadowed``.

    Parameters
    ----------
    aovs
        Channels of the reference, as returned by :func:`harness.imageio.read_exr`.
    unoccluded_aovs
        Channels of the unshadowed render, if one was made.

    Returns
    -------
    dict of str to ndarray
        Mask name -> boolean ``(H, W)`` array.

    Raises
    ------
    ValueError
        If ``object_id`` is not integral, or ``unoccluded_aovs`` is given and either lacks ``diffuse`` or
        ``specular``.
    """
    masks: dict[str, np.ndarray] = {}
    if "object_id" in aovs:
        ids = object_ids(aovs["object_id"])
        masks["covered"] = covered(ids)
        masks["background"] = background(ids)
        masks["silhouette_band"] = silhouette_band(ids)
        if _has(aovs, "depth", "position"):
            masks["self_occlusion_band"] = self_occlusion_band(ids, aov(aovs, "depth"), aov(aovs, "position"))
            masks["interior"] = masks["covered"] & ~masks["silhouette_band"] & ~masks["self_occlusion_band"]
        else:
            masks["interior"] = interior(ids)
        for identifier in np.unique(ids[ids > 0]):
            masks[f"object_{identifier}"] = ids == identifier
    if _has(aovs, *TERMS):
        masks["highlight"] = highlight(aov(aovs, "specular"), aov(aovs, "diffuse"), aov(aovs, "ambient"))
    lights = shadow_lights(aovs)
    if lights and "object_id" in aovs:
        # Per-light shadow AOVs (1: light k blocked); pixels whose shadow a float32 renderer may decide either
        # way (``shadow_uncertain``) are neither in a shadow nor lit.
        per_light = {k: np.asarray(aovs[f"shadow.{k}"]) > 0 for k in lights}
        for k, mask in per_light.items():
            masks[f"shadow_{k}"] = mask
        masks["shadow"] = np.logical_or.reduce(list(per_light.values()))
        uncertain = np.asarray(aovs["shadow_uncertain"]) > 0 if "shadow_uncertain" in aovs else False
        masks["lit"] = masks["covered"] & ~masks["shadow"] & ~uncertain
    if unoccluded_aovs is not None:
        for name, channels in (("aovs", aovs), ("unoccluded_aovs", unoccluded_aovs)):
            if not _has(channels, "diffuse", "specular"):
                raise ValueError(f"{name} needs diffuse and specular AOVs for the shadowed mask")
        masks["shadowed"] = shadowed(_direct(aovs), _direct(unoccluded_aovs))
    return masks
