"""The rows the rasterizer's kernels share, field by field: light rows, material rows, the model's terms, a
fragment's output row and the AOV requests.

Each name is the index of its field's first column (a field of 3 is RGB or XYZ); ``*_FIELDS`` is a row's
width. Plain module-level ints, so that numba folds them as compile-time constants: a named field costs the
kernels nothing over the raw index.
"""

from __future__ import annotations

from harness.registry import specular_model

#: Light kinds (:data:`L_KIND`).
POINT, SPOT, DIRECTIONAL = 0, 1, 2

# A light row: kind, shadows (1: casts shadow rays), position, unit axis (spot) or unit direction to the light
# (directional), intensity, attenuation c0 c1 c2, 1 − cos(cutoff) (harness.registry.cone_edge; in float32
# cos(0.01°) rounds to 1, 1 − cos keeps full precision) and the cone exponent.
L_KIND = 0
L_SHADOWS = 1
L_POS = 2
L_AXIS = 5
L_INTENSITY = 8
L_ATTENUATION = 11
L_CONE = 14
L_EXPONENT = 15
LIGHT_FIELDS = 16

#: The specular models the shaders have a kernel for, by their code in the material row (the registry's).
PHONG_MODEL, BLINN_PHONG = specular_model("phong").code, specular_model("blinn-phong").code
MODEL_CODES = {"phong": PHONG_MODEL, "blinn-phong": BLINN_PHONG}

# A material row: ka, kd, ks (RGB each), the exponent n and the specular model's code (MODEL_CODES).
M_KA = 0
M_KD = 3
M_KS = 6
M_N = 9
M_MODEL = 10
MATERIAL_FIELDS = 11

# The model's terms at a point, from the offset they are written at: ambient, diffuse, specular (RGB each).
T_AMBIENT = 0
T_DIFFUSE = 3
T_SPECULAR = 6
TERM_FIELDS = 9

# A fragment's output row: the colour (the terms summed), then the terms. Flat and Gouraud varyings begin
# with the same columns (the terms only where asked for), then the normal.
O_RGB = 0
O_TERMS = 3
OUT_FIELDS = O_TERMS + TERM_FIELDS

# The AOV requests of the fragment stage (bools): the terms (any of them), normal, depth, position, object id
# and coverage.
W_TERMS = 0
W_NORMAL = 1
W_DEPTH = 2
W_POSITION = 3
W_OBJECT = 4
W_COVERAGE = 5
WANT_FIELDS = 6
