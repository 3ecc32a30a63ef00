"""The Utah teapot: Martin Newell's 32 bicubic Bezier patches, evaluated and triangulated.

Data
----
The 306 control points and 32 patches (rim 4, body 8, handle 4, spout 4, lid 8, bottom 4) are copied
verbatim, by a script rather than by hand, from K-3D's ``k3dsdk/teapot.cpp`` (github.com/K-3D/k3d, commit
17ef1bf060ea2d0c88f601f519b8ffdecd341de9): Newell's data as distributed with Frank Crow's bottom added.
They agree to within the 5e-5 rounding of that file's 4-decimal copy in scratchapixel's
``bezier-curve-rendering-utah-teapot/teapotdata.h`` (github.com/scratchapixel/scratchapixel-code).
Patch indices are one-based as published. Points 205, 206, 216 and 223 are used by no patch: they are
copies of the lid's tip nudged by 0.002, which the original lid patches used (as in the ``teasetorig``
archive quoted in freeglut's ``src/fg_teapot_data.h``) and this version replaced by the tip itself.

Frame
-----
The data is Z-up. :func:`teapot_patch_control_points` and :func:`teapot_mesh` turn it by -90 degrees about
x, ``(x, y, z) -> (x, z, -y)`` (a proper rotation, so windings keep their sense): Y up, the base on the
plane y = 0 (the bottom's centre and outer ring; without the bottom the body's lowest ring is at
y = 0.15), the spout towards +x and the handle towards -x, unscaled (the lid knob's tip is at y = 3.15).
The body is symmetric under x -> -x and under z -> -z, so the centre of its bounding box is x = z = 0.

Surface
-------
The teapot is not watertight: the lid's edge (radius 1.3) stops 0.1 short of the rim's inner lip
(radius 1.4), both at y = 2.4, and the spout and the handle are tubes open at both ends. The spout's
base and the handle's ends lie (almost wholly) inside the body, which the tubes pierce without sharing
an edge with it; the handle's lower end touches the body at one control point that they share.

For every patch of this data dP/du x dP/dv points into the teapot, u running over the four rows of a
patch's 16 indices and v along a row; :func:`teapot_mesh` winds its triangles the other way, so that they
face out. No patch is wound against the others, so none needs flipping.
"""

from __future__ import annotations

from math import comb
from numbers import Integral

import numpy as np

# The 306 control points (x, y, z) as published: Z up.
NEWELL_CONTROL_POINTS_Z_UP = (
    # rim: points 1-48
    (1.4, 0.0, 2.4), (1.4, -0.784, 2.4), (0.784, -1.4, 2.4), (0.0, -1.4, 2.4), (1.3375, 0.0, 2.53125),
    (1.3375, -0.749, 2.53125), (0.749, -1.3375, 2.53125), (0.0, -1.3375, 2.53125), (1.4375, 0.0, 2.53125),
    (1.4375, -0.805, 2.53125), (0.805, -1.4375, 2.53125), (0.0, -1.4375, 2.53125), (1.5, 0.0, 2.4),
    (1.5, -0.84, 2.4), (0.84, -1.5, 2.4), (0.0, -1.5, 2.4), (-0.784, -1.4, 2.4), (-1.4, -0.784, 2.4),
    (-1.4, 0.0, 2.4), (-0.749, -1.3375, 2.53125), (-1.3375, -0.749, 2.53125), (-1.3375, 0.0, 2.53125),
    (-0.805, -1.4375, 2.53125), (-1.4375, -0.805, 2.53125), (-1.4375, 0.0, 2.53125), (-0.84, -1.5, 2.4),
    (-1.5, -0.84, 2.4), (-1.5, 0.0, 2.4), (-1.4, 0.784, 2.4), (-0.784, 1.4, 2.4), (0.0, 1.4, 2.4),
    (-1.3375, 0.749, 2.53125), (-0.749, 1.3375, 2.53125), (0.0, 1.3375, 2.53125), (-1.4375, 0.805, 2.53125),
    (-0.805, 1.4375, 2.53125), (0.0, 1.4375, 2.53125), (-1.5, 0.84, 2.4), (-0.84, 1.5, 2.4), (0.0, 1.5, 2.4),
    (0.784, 1.4, 2.4), (1.4, 0.784, 2.4), (0.749, 1.3375, 2.53125), (1.3375, 0.749, 2.53125),
    (0.805, 1.4375, 2.53125), (1.4375, 0.805, 2.53125), (0.84, 1.5, 2.4), (1.5, 0.84, 2.4),
    # body: points 49-120
    (1.75, 0.0, 1.875), (1.75, -0.98, 1.875), (0.98, -1.75, 1.875), (0.0, -1.75, 1.875), (2.0, 0.0, 1.35),
    (2.0, -1.12, 1.35), (1.12, -2.0, 1.35), (0.0, -2.0, 1.35), (2.0, 0.0, 0.9), (2.0, -1.12, 0.9),
    (1.12, -2.0, 0.9), (0.0, -2.0, 0.9), (-0.98, -1.75, 1.875), (-1.75, -0.98, 1.875), (-1.75, 0.0, 1.875),
    (-1.12, -2.0, 1.35), (-2.0, -1.12, 1.35), (-2.0, 0.0, 1.35), (-1.12, -2.0, 0.9), (-2.0, -1.12, 0.9),
    (-2.0, 0.0, 0.9), (-1.75, 0.98, 1.875), (-0.98, 1.75, 1.875), (0.0, 1.75, 1.875), (-2.0, 1.12, 1.35),
    (-1.12, 2.0, 1.35), (0.0, 2.0, 1.35), (-2.0, 1.12, 0.9), (-1.12, 2.0, 0.9), (0.0, 2.0, 0.9),
    (0.98, 1.75, 1.875), (1.75, 0.98, 1.875), (1.12, 2.0, 1.35), (2.0, 1.12, 1.35), (1.12, 2.0, 0.9),
    (2.0, 1.12, 0.9), (2.0, 0.0, 0.45), (2.0, -1.12, 0.45), (1.12, -2.0, 0.45), (0.0, -2.0, 0.45),
    (1.5, 0.0, 0.225), (1.5, -0.84, 0.225), (0.84, -1.5, 0.225), (0.0, -1.5, 0.225), (1.5, 0.0, 0.15),
    (1.5, -0.84, 0.15), (0.84, -1.5, 0.15), (0.0, -1.5, 0.15), (-1.12, -2.0, 0.45), (-2.0, -1.12, 0.45),
    (-2.0, 0.0, 0.45), (-0.84, -1.5, 0.225), (-1.5, -0.84, 0.225), (-1.5, 0.0, 0.225), (-0.84, -1.5, 0.15),
    (-1.5, -0.84, 0.15), (-1.5, 0.0, 0.15), (-2.0, 1.12, 0.45), (-1.12, 2.0, 0.45), (0.0, 2.0, 0.45),
    (-1.5, 0.84, 0.225), (-0.84, 1.5, 0.225), (0.0, 1.5, 0.225), (-1.5, 0.84, 0.15), (-0.84, 1.5, 0.15),
    (0.0, 1.5, 0.15), (1.12, 2.0, 0.45), (2.0, 1.12, 0.45), (0.84, 1.5, 0.225), (1.5, 0.84, 0.225),
    (0.84, 1.5, 0.15), (1.5, 0.84, 0.15),
    # handle: points 121-161
    (-1.6, 0.0, 2.025), (-1.6, -0.3, 2.025), (-1.5, -0.3, 2.25), (-1.5, 0.0, 2.25), (-2.3, 0.0, 2.025),
    (-2.3, -0.3, 2.025), (-2.5, -0.3, 2.25), (-2.5, 0.0, 2.25), (-2.7, 0.0, 2.025), (-2.7, -0.3, 2.025),
    (-3.0, -0.3, 2.25), (-3.0, 0.0, 2.25), (-2.7, 0.0, 1.8), (-2.7, -0.3, 1.8), (-3.0, -0.3, 1.8),
    (-3.0, 0.0, 1.8), (-1.5, 0.3, 2.25), (-1.6, 0.3, 2.025), (-2.5, 0.3, 2.25), (-2.3, 0.3, 2.025),
    (-3.0, 0.3, 2.25), (-2.7, 0.3, 2.025), (-3.0, 0.3, 1.8), (-2.7, 0.3, 1.8), (-2.7, 0.0, 1.575),
    (-2.7, -0.3, 1.575), (-3.0, -0.3, 1.35), (-3.0, 0.0, 1.35), (-2.5, 0.0, 1.125), (-2.5, -0.3, 1.125),
    (-2.65, -0.3, 0.9375), (-2.65, 0.0, 0.9375), (-2.0, -0.3, 0.9), (-1.9, -0.3, 0.6), (-1.9, 0.0, 0.6),
    (-3.0, 0.3, 1.35), (-2.7, 0.3, 1.575), (-2.65, 0.3, 0.9375), (-2.5, 0.3, 1.125), (-1.9, 0.3, 0.6),
    (-2.0, 0.3, 0.9),
    # spout: points 162-203
    (1.7, 0.0, 1.425), (1.7, -0.66, 1.425), (1.7, -0.66, 0.6), (1.7, 0.0, 0.6), (2.6, 0.0, 1.425),
    (2.6, -0.66, 1.425), (3.1, -0.66, 0.825), (3.1, 0.0, 0.825), (2.3, 0.0, 2.1), (2.3, -0.25, 2.1),
    (2.4, -0.25, 2.025), (2.4, 0.0, 2.025), (2.7, 0.0, 2.4), (2.7, -0.25, 2.4), (3.3, -0.25, 2.4),
    (3.3, 0.0, 2.4), (1.7, 0.66, 0.6), (1.7, 0.66, 1.425), (3.1, 0.66, 0.825), (2.6, 0.66, 1.425),
    (2.4, 0.25, 2.025), (2.3, 0.25, 2.1), (3.3, 0.25, 2.4), (2.7, 0.25, 2.4), (2.8, 0.0, 2.475),
    (2.8, -0.25, 2.475), (3.525, -0.25, 2.49375), (3.525, 0.0, 2.49375), (2.9, 0.0, 2.475),
    (2.9, -0.15, 2.475), (3.45, -0.15, 2.5125), (3.45, 0.0, 2.5125), (2.8, 0.0, 2.4), (2.8, -0.15, 2.4),
    (3.2, -0.15, 2.4), (3.2, 0.0, 2.4), (3.525, 0.25, 2.49375), (2.8, 0.25, 2.475), (3.45, 0.15, 2.5125),
    (2.9, 0.15, 2.475), (3.2, 0.15, 2.4), (2.8, 0.15, 2.4),
    # lid: points 204-269
    (0.0, 0.0, 3.15), (0.0, -0.002, 3.15), (0.002, 0.0, 3.15), (0.8, 0.0, 3.15), (0.8, -0.45, 3.15),
    (0.45, -0.8, 3.15), (0.0, -0.8, 3.15), (0.0, 0.0, 2.85), (0.2, 0.0, 2.7), (0.2, -0.112, 2.7),
    (0.112, -0.2, 2.7), (0.0, -0.2, 2.7), (-0.002, 0.0, 3.15), (-0.45, -0.8, 3.15), (-0.8, -0.45, 3.15),
    (-0.8, 0.0, 3.15), (-0.112, -0.2, 2.7), (-0.2, -0.112, 2.7), (-0.2, 0.0, 2.7), (0.0, 0.002, 3.15),
    (-0.8, 0.45, 3.15), (-0.45, 0.8, 3.15), (0.0, 0.8, 3.15), (-0.2, 0.112, 2.7), (-0.112, 0.2, 2.7),
    (0.0, 0.2, 2.7), (0.45, 0.8, 3.15), (0.8, 0.45, 3.15), (0.112, 0.2, 2.7), (0.2, 0.112, 2.7),
    (0.4, 0.0, 2.55), (0.4, -0.224, 2.55), (0.224, -0.4, 2.55), (0.0, -0.4, 2.55), (1.3, 0.0, 2.55),
    (1.3, -0.728, 2.55), (0.728, -1.3, 2.55), (0.0, -1.3, 2.55), (1.3, 0.0, 2.4), (1.3, -0.728, 2.4),
    (0.728, -1.3, 2.4), (0.0, -1.3, 2.4), (-0.224, -0.4, 2.55), (-0.4, -0.224, 2.55), (-0.4, 0.0, 2.55),
    (-0.728, -1.3, 2.55), (-1.3, -0.728, 2.55), (-1.3, 0.0, 2.55), (-0.728, -1.3, 2.4), (-1.3, -0.728, 2.4),
    (-1.3, 0.0, 2.4), (-0.4, 0.224, 2.55), (-0.224, 0.4, 2.55), (0.0, 0.4, 2.55), (-1.3, 0.728, 2.55),
    (-0.728, 1.3, 2.55), (0.0, 1.3, 2.55), (-1.3, 0.728, 2.4), (-0.728, 1.3, 2.4), (0.0, 1.3, 2.4),
    (0.224, 0.4, 2.55), (0.4, 0.224, 2.55), (0.728, 1.3, 2.55), (1.3, 0.728, 2.55), (0.728, 1.3, 2.4),
    (1.3, 0.728, 2.4),
    # bottom: points 270-306
    (0.0, 0.0, 0.0), (1.5, 0.0, 0.15), (1.5, 0.84, 0.15), (0.84, 1.5, 0.15), (0.0, 1.5, 0.15),
    (1.5, 0.0, 0.075), (1.5, 0.84, 0.075), (0.84, 1.5, 0.075), (0.0, 1.5, 0.075), (1.425, 0.0, 0.0),
    (1.425, 0.798, 0.0), (0.798, 1.425, 0.0), (0.0, 1.425, 0.0), (-0.84, 1.5, 0.15), (-1.5, 0.84, 0.15),
    (-1.5, 0.0, 0.15), (-0.84, 1.5, 0.075), (-1.5, 0.84, 0.075), (-1.5, 0.0, 0.075), (-0.798, 1.425, 0.0),
    (-1.425, 0.798, 0.0), (-1.425, 0.0, 0.0), (-1.5, -0.84, 0.15), (-0.84, -1.5, 0.15), (0.0, -1.5, 0.15),
    (-1.5, -0.84, 0.075), (-0.84, -1.5, 0.075), (0.0, -1.5, 0.075), (-1.425, -0.798, 0.0),
    (-0.798, -1.425, 0.0), (0.0, -1.425, 0.0), (0.84, -1.5, 0.15), (1.5, -0.84, 0.15), (0.84, -1.5, 0.075),
    (1.5, -0.84, 0.075), (0.798, -1.425, 0.0), (1.425, -0.798, 0.0),
)

# The 32 patches as published: 16 one-based control point numbers each, four rows of four.
NEWELL_PATCHES_ONE_BASED = (
    # rim
    (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16),
    (4, 17, 18, 19, 8, 20, 21, 22, 12, 23, 24, 25, 16, 26, 27, 28),
    (19, 29, 30, 31, 22, 32, 33, 34, 25, 35, 36, 37, 28, 38, 39, 40),
    (31, 41, 42, 1, 34, 43, 44, 5, 37, 45, 46, 9, 40, 47, 48, 13),
    # body
    (13, 14, 15, 16, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60),
    (16, 26, 27, 28, 52, 61, 62, 63, 56, 64, 65, 66, 60, 67, 68, 69),
    (28, 38, 39, 40, 63, 70, 71, 72, 66, 73, 74, 75, 69, 76, 77, 78),
    (40, 47, 48, 13, 72, 79, 80, 49, 75, 81, 82, 53, 78, 83, 84, 57),
    (57, 58, 59, 60, 85, 86, 87, 88, 89, 90, 91, 92, 93, 94, 95, 96),
    (60, 67, 68, 69, 88, 97, 98, 99, 92, 100, 101, 102, 96, 103, 104, 105),
    (69, 76, 77, 78, 99, 106, 107, 108, 102, 109, 110, 111, 105, 112, 113, 114),
    (78, 83, 84, 57, 108, 115, 116, 85, 111, 117, 118, 89, 114, 119, 120, 93),
    # handle
    (121, 122, 123, 124, 125, 126, 127, 128, 129, 130, 131, 132, 133, 134, 135, 136),
    (124, 137, 138, 121, 128, 139, 140, 125, 132, 141, 142, 129, 136, 143, 144, 133),
    (133, 134, 135, 136, 145, 146, 147, 148, 149, 150, 151, 152, 69, 153, 154, 155),
    (136, 143, 144, 133, 148, 156, 157, 145, 152, 158, 159, 149, 155, 160, 161, 69),
    # spout
    (162, 163, 164, 165, 166, 167, 168, 169, 170, 171, 172, 173, 174, 175, 176, 177),
    (165, 178, 179, 162, 169, 180, 181, 166, 173, 182, 183, 170, 177, 184, 185, 174),
    (174, 175, 176, 177, 186, 187, 188, 189, 190, 191, 192, 193, 194, 195, 196, 197),
    (177, 184, 185, 174, 189, 198, 199, 186, 193, 200, 201, 190, 197, 202, 203, 194),
    # lid
    (204, 204, 204, 204, 207, 208, 209, 210, 211, 211, 211, 211, 212, 213, 214, 215),
    (204, 204, 204, 204, 210, 217, 218, 219, 211, 211, 211, 211, 215, 220, 221, 222),
    (204, 204, 204, 204, 219, 224, 225, 226, 211, 211, 211, 211, 222, 227, 228, 229),
    (204, 204, 204, 204, 226, 230, 231, 207, 211, 211, 211, 211, 229, 232, 233, 212),
    (212, 213, 214, 215, 234, 235, 236, 237, 238, 239, 240, 241, 242, 243, 244, 245),
    (215, 220, 221, 222, 237, 246, 247, 248, 241, 249, 250, 251, 245, 252, 253, 254),
    (222, 227, 228, 229, 248, 255, 256, 257, 251, 258, 259, 260, 254, 261, 262, 263),
    (229, 232, 233, 212, 257, 264, 265, 234, 260, 266, 267, 238, 263, 268, 269, 242),
    # bottom
    (270, 270, 270, 270, 279, 280, 281, 282, 275, 276, 277, 278, 271, 272, 273, 274),
    (270, 270, 270, 270, 282, 289, 290, 291, 278, 286, 287, 288, 274, 283, 284, 285),
    (270, 270, 270, 270, 291, 298, 299, 300, 288, 295, 296, 297, 285, 292, 293, 294),
    (270, 270, 270, 270, 300, 305, 306, 279, 297, 303, 304, 275, 294, 301, 302, 271),
)

PATCH_PARTS: dict[str, range] = {
    "rim": range(0, 4),
    "body": range(4, 12),
    "handle": range(12, 16),
    "spout": range(16, 20),
    "lid": range(20, 28),
    "bottom": range(28, 32),
}
"""Zero-based patch indices of each part of the teapot, in the order of the data."""

MIN_TESSELLATION = 2
"""The coarsest :func:`teapot_mesh`. At 1 segment a patch is two triangles through its corners, and the
spout tip's corners are collinear, so those triangles have zero area."""

WELD_TOLERANCE = 1e-9
"""Vertices closer than this are one. Patches sharing an edge evaluate it to within float rounding
(~1e-15), while distinct vertices stay farther apart than ~4 / tessellation**2 (neighbours next to the
lid's tip), which is above 1e-9 for any tessellation below ~60000."""

# (x, y, z) Z-up -> (x, z, -y) Y-up: rows are the new axes.
_Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def teapot_patch_control_points(*, bottom: bool = True) -> np.ndarray:
    """The control points of every patch in the harness frame (Y up).

    Parameters
    ----------
    bottom : bool
        Include the four bottom patches (the last four).

    Returns
    -------
    numpy.ndarray
        (32, 4, 4, 3) float64, or (28, 4, 4, 3) without the bottom: ``[patch, row, column, xyz]``.
    """
    points = np.asarray(NEWELL_CONTROL_POINTS_Z_UP, dtype=np.float64) @ _Z_UP_TO_Y_UP.T
    patches = np.asarray(NEWELL_PATCHES_ONE_BASED, dtype=np.int64) - 1
    if not bottom:
        patches = patches[: PATCH_PARTS["bottom"].start]
    return points[patches].reshape(-1, 4, 4, 3)


def _bernstein_cubic(t: np.ndarray) -> np.ndarray:
    """(len(t), 4): the cubic Bernstein polynomials C(3, i) t^i (1 - t)^(3 - i), i = 0..3."""
    return np.stack([comb(3, i) * t**i * (1.0 - t) ** (3 - i) for i in range(4)], axis=-1)


def _parameters(values, name: str) -> np.ndarray:
    t = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if t.ndim != 1 or not np.all((t >= 0.0) & (t <= 1.0)):
        raise ValueError(f"{name}: must be a scalar or 1-D sequence of parameters in [0, 1], got {values!r}")
    return t


def bezier_patch_points(patch_control_points, u, v) -> np.ndarray:
    """Evaluate a bicubic Bezier patch on the grid ``u x v``.

    ``P(u, v) = sum_ij B_i(u) B_j(v) K_ij`` with the cubic Bernstein basis ``B_i``.

    Parameters
    ----------
    patch_control_points : array_like
        (4, 4, 3) control points ``K[row, column]``; ``u`` runs over the rows, ``v`` along a row.
    u, v : float or array_like
        Parameters in [0, 1], each a scalar or a 1-D sequence.

    Returns
    -------
    numpy.ndarray
        (len(u), len(v), 3) float64 points.

    Raises
    ------
    ValueError
        If the control points are not (4, 4, 3) finite numbers, or a parameter lies outside [0, 1].
    """
    control = np.asarray(patch_control_points, dtype=np.float64)
    if control.shape != (4, 4, 3) or not np.all(np.isfinite(control)):
        raise ValueError(f"patch_control_points: must be a finite (4, 4, 3) array, got shape {control.shape}")
    bu = _bernstein_cubic(_parameters(u, "u"))
    bv = _bernstein_cubic(_parameters(v, "v"))
    return np.einsum("ui,vj,ijk->uvk", bu, bv, control)


def _grid_triangles(segments: int) -> np.ndarray:
    """(2 * segments**2, 3) triangles over a (segments + 1)**2 grid, numbered row (u) by row.

    Each quad (i, j) gives (i j, i j+1, i+1 j+1) and (i j, i+1 j+1, i+1 j): their right-hand normal is
    dP/dv x dP/du, outward for this data (see the module docstring).
    """
    index = np.arange((segments + 1) ** 2).reshape(segments + 1, segments + 1)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])


#: The 13 offsets from a cell to its neighbours whose first non-zero component is positive: of every two
#: neighbouring cells, one is at one of these offsets from the other.
_HALF_NEIGHBOURHOOD = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                                if (i, j, k) > (0, 0, 0)], dtype=np.int64)

#: The side of :func:`_pairs_within`'s cells, in tolerances: large enough that few points lie within a tolerance
#: of a side (only those look into the neighbouring cells), small enough that a cell holds one cluster of welded
#: points (distinct vertices are farther apart; see :data:`WELD_TOLERANCE`).
_CELL_SIDE = 256


def _cell_keys(cells: np.ndarray) -> np.ndarray:
    """One int64 per cell (products wrap): equal cells have equal keys; unequal ones rarely do."""
    return cells[:, 0] * 73856093 ^ cells[:, 1] * 19349663 ^ cells[:, 2] * 83492791


def _expand(queries: np.ndarray, start: np.ndarray, count: np.ndarray, order: np.ndarray):
    """Every ``(query, order[start + k])`` for ``k < count``: each query against the points of a run."""
    first = np.repeat(queries, count)
    rank_in_run = np.arange(len(first)) - np.repeat(np.cumsum(count) - count, count)
    return first, order[np.repeat(start, count) + rank_in_run]


def _pairs_within(points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs ``(i, j)`` of distinct points at most ``tolerance`` apart (each pair at least once).

    Points are binned into cubes, so two points that close lie in one cube or in neighbouring ones, and then
    both lie within ``tolerance`` of the sides between. The candidates are the other points of a point's cube
    and, for a point that near a side, of the cube beyond it; cubes are looked up by key (a rare collision of
    keys only adds candidates). Candidates are kept if they are close enough.
    """
    side = _CELL_SIDE * tolerance
    cells = np.floor(points / side).astype(np.int64)
    keys = _cell_keys(cells)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    # Twice the tolerance: a point's distance to its cube's sides is computed with rounding.
    offset_from_low_side = points - cells * side
    near = np.stack([offset_from_low_side <= 2 * tolerance, offset_from_low_side >= side - 2 * tolerance])

    run_starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    run_of = np.cumsum(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]]) - 1
    run_counts = np.diff(np.r_[run_starts, len(points)])
    candidates = [_expand(order, run_starts[run_of], run_counts[run_of], order)]
    for offset in _HALF_NEIGHBOURHOOD:
        # Near the low side along an axis where the offset is -1, the high side where it is +1.
        needed = np.all([near[(d + 1) // 2, :, axis] for axis, d in enumerate(offset) if d], axis=0)
        queries = np.flatnonzero(needed)
        wanted = _cell_keys(cells[queries] + offset)
        start = np.searchsorted(sorted_keys, wanted, side="left")
        count = np.searchsorted(sorted_keys, wanted, side="right") - start
        candidates.append(_expand(queries, start, count, order))
    first, second = (np.concatenate(column) for column in zip(*candidates, strict=True))
    close = (np.sum((points[first] - points[second]) ** 2, axis=1) <= tolerance**2) & (first != second)
    return first[close], second[close]


def _weld(points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge points closer than ``tolerance`` (transitively); keep them in order of first appearance.

    Returns the merged points and, for every input point, the index of its merged point. Each point ends
    labelled with the smallest index of its cluster (close pairs pass the smaller label on until none
    changes), so the labels in increasing order are the clusters in order of first appearance.
    """
    first, second = _pairs_within(points, tolerance)
    label = np.arange(len(points))
    while True:
        before = label.copy()
        smaller = np.minimum(label[first], label[second])
        np.minimum.at(label, first, smaller)
        np.minimum.at(label, second, smaller)
        label = label[label]
        if np.array_equal(label, before):
            break
    kept, merged_index = np.unique(label, return_inverse=True)
    return points[kept], merged_index


def teapot_triangle_count(tessellation: int, *, bottom: bool = True) -> int:
    """The number of triangles :func:`teapot_mesh` makes (its docstring says why), without making them."""
    return 64 * tessellation**2 - 8 * tessellation if bottom else 56 * tessellation**2 - 4 * tessellation


def teapot_mesh(tessellation: int = 8, *, bottom: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate the teapot's patches at ``tessellation`` segments per patch side.

    Every patch is sampled on a uniform ``(tessellation + 1)**2`` parameter grid and split into two
    triangles per cell. Vertices that patches share (equal within :data:`WELD_TOLERANCE`) are merged, and
    the triangles that then repeat a vertex are dropped: they are the zero-area ones along the patch edges
    that collapse to the lid's tip and the bottom's centre, one per cell on such an edge. That leaves
    ``2 n**2`` triangles per patch less ``n`` per collapsed edge: ``64 n**2 - 8 n`` with the bottom,
    ``56 n**2 - 4 n`` without, for ``n = tessellation``.

    Parameters
    ----------
    tessellation : int
        Segments per patch side, >= :data:`MIN_TESSELLATION`.
    bottom : bool
        Include the bottom (four patches that Frank Crow added; Newell's teapot had none).

    Returns
    -------
    vertices : numpy.ndarray
        (V, 3) float64 positions in the harness frame (Y up, base at y = 0; see the module docstring).
    faces : numpy.ndarray
        (F, 3) int64 vertex indices, counter-clockwise seen from outside (right-hand normal points out).

    Raises
    ------
    ValueError
        If ``tessellation`` is not an integer >= :data:`MIN_TESSELLATION`.
    """
    is_integer = isinstance(tessellation, Integral) and not isinstance(tessellation, bool)
    if not is_integer or tessellation < MIN_TESSELLATION:
        raise ValueError(f"tessellation: must be an integer >= {MIN_TESSELLATION}, got {tessellation!r}")
    segments = int(tessellation)

    t = np.linspace(0.0, 1.0, segments + 1)
    patches = teapot_patch_control_points(bottom=bottom)
    points = np.concatenate([bezier_patch_points(control, t, t).reshape(-1, 3) for control in patches])
    grid = _grid_triangles(segments)
    faces = np.concatenate([grid + k * (segments + 1) ** 2 for k in range(len(patches))])

    vertices, welded_index = _weld(points, WELD_TOLERANCE)
    faces = welded_index[faces]
    a, b, c = faces.T
    repeats_a_vertex = (a == b) | (b == c) | (c == a)
    return vertices, faces[~repeats_a_vertex].astype(np.int64)
