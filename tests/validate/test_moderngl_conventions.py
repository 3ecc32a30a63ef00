"""The real pipelines' conventions of ``examples/moderngl_renderer.py``, each switch against its closed form.

Every image is the example's, drawn as ``harness validate`` runs it, from scenes exported with
``harness export`` at their own size (variants are changed in the scene model, then exported). A switch is
checked against what it claims, computed from other renders of the same renderer or from the harness's
float64 oracle, never only by "it differs".

Error model (float32 GPU, ε = 6e-8):

- :data:`CODE`: a PNG code is round(255·f(v)) of the GPU's float32 f(v), ours of a float64 f(v): a value
  within float32 rounding of a half code rounds either way, so codes may differ by 1 and never by more;
- :data:`ENCODED`: GLSL's pow is exp2(y·log2 c) in float32: a few ulp of values in [0, 1]; measured on
  llvmpipe at most 2.0e-7, so 1e-6;
- :data:`SPLIT_SUM`: the separately summed terms round their products in another order than the one sum of
  the renders they are compared with: a few ulp (2.4e-7 at 2) of values below 4; measured at most 3.3e-7,
  so 2e-6;
- :data:`VERTEX`: a vertex colour of the GPU (float32 vertex data, its own exp and log) against the float64
  oracle: cosⁿα turns a relative error δ of cos α into n·δ (n = 30 here); measured at most 1.8e-7 relative,
  so 2e-6 × max(1, |v|); a switch "matters" where it moves a vertex colour by 100 times that.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from environment_support import require_egl
from validate_support import EXAMPLES, MODERNGL_RENDERER

from harness.export import export_scene
from harness.imageio import read_image, srgb_encode
from harness.scene import model as m
from harness.scene.catalog import resolve_scene
from harness.shading import oracle

CODE = 1
ENCODED = 1e-6
SPLIT_SUM = 2e-6
VERTEX = 2e-6
#: The closed forms of ``--png`` / ``--encode``: f of values already clipped to [0, 1].
ENCODINGS = {"linear": lambda c: c, "srgb": srgb_encode, "gamma2.2": lambda c: c ** (1 / 2.2)}


@pytest.fixture(scope="module", autouse=True)
def egl():
    require_egl()


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    """``export(name, scene)``: ``scene`` (by default the canonical scene ``name``) exported once per module."""
    root = tmp_path_factory.mktemp("gl-conventions")
    made: dict[str, Path] = {}

    def get(name: str, scene: m.Scene | None = None) -> Path:
        if name not in made:
            made[name] = export_scene(scene or resolve_scene(name), root / name)
        return made[name]

    return get


@functools.cache
def draw(scene_json: Path, shading: str, *options: str) -> np.ndarray:
    """The example's image, run as ``harness validate`` runs it: a float array, or the PNG's path with --png."""
    suffix = ".png" if "--png" in options else ".npy"
    out = scene_json.parent / f"{shading}{''.join(options)}{suffix}"
    command = [word.format(python=sys.executable, scene=scene_json, out=out, shading=shading)
               for word in shlex.split(MODERNGL_RENDERER)]
    done = subprocess.run([*command, *options], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    if suffix == ".png":
        return out
    image = np.load(out).astype(np.float64)
    image.flags.writeable = False
    return image


def with_material(scene: m.Scene, **changes) -> m.Scene:
    return dataclasses.replace(scene, materials={name: dataclasses.replace(material, **changes)
                                                 for name, material in scene.materials.items()})


def with_lights(scene: m.Scene, **changes) -> m.Scene:
    return dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, **changes) for light in scene.lights))


# -- output encodings ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("framebuffer", [(), ("--8bit",)])
@pytest.mark.parametrize("encoding", list(ENCODINGS))
def test_png_codes_are_the_encoding_of_the_clipped_float_image(export, encoding, framebuffer):
    scene_json = export("specular_sphere")
    linear = draw(scene_json, "phong")
    assert linear.max() > 1.0  # the highlight exceeds 1: the clip is exercised
    decoded, _ = read_image(draw(scene_json, "phong", *framebuffer, "--png", encoding))  # as sRGB
    codes = np.rint(srgb_encode(decoded) * 255.0)  # the file's codes again (sRGB round trip ≪ 0.5 code)
    expected = np.rint(255.0 * ENCODINGS[encoding](np.clip(linear, 0.0, 1.0)))
    assert np.abs(codes - expected).max() <= CODE
    assert (codes == expected).mean() > 0.99


@pytest.mark.parametrize("encoding", ["srgb", "gamma2.2"])
def test_encoded_npy_is_the_encoding_of_the_clipped_float_image(export, encoding):
    scene_json = export("specular_sphere")
    linear = draw(scene_json, "phong")
    encoded = draw(scene_json, "phong", "--encode", encoding)
    np.testing.assert_allclose(encoded, ENCODINGS[encoding](np.clip(linear, 0.0, 1.0)), rtol=0, atol=ENCODED)


# -- the colour sum -------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def terms(export):
    """Phong renders of the specular sphere with ks raised to 1.5 (its specular alone then exceeds 1): the
    full model, ambient + diffuse (ks = 0) and the specular alone (ka = kd = 0)."""
    scene = with_material(resolve_scene("specular_sphere"), ks=(1.5, 1.5, 1.5))
    full = export("shiny", scene)
    primary = draw(export("shiny-ks0", with_material(scene, ks=(0.0, 0.0, 0.0))), "phong")
    secondary = draw(export("shiny-specular", with_material(scene, ka=(0.0,) * 3, kd=(0.0,) * 3)), "phong")
    assert secondary.max() > 1.0 and primary.max() > 1.0
    return full, primary, secondary


def test_separate_specular_is_the_sum_of_the_clamped_primary_and_secondary_colours(terms):
    full, primary, secondary = terms
    image = draw(full, "phong", "--separate-specular")
    np.testing.assert_allclose(image, np.clip(primary, 0, 1) + np.clip(secondary, 0, 1), rtol=0, atol=SPLIT_SUM)
    assert (image[(primary >= 1.0) & (secondary > 0.1)] > 1.0).all()  # the sum may exceed 1


def test_saturate_diffuse_clamps_only_ambient_plus_diffuse(terms):
    full, primary, secondary = terms
    image = draw(full, "phong", "--saturate-diffuse")
    np.testing.assert_allclose(image, np.clip(primary, 0, 1) + secondary, rtol=0, atol=SPLIT_SUM)
    assert image.max() > draw(full, "phong", "--separate-specular").max() + 0.1  # its specular is unclamped


# -- exponents, viewer, gate -----------------------------------------------------------------------------------

def test_max_shininess_caps_the_exponent_only_where_it_is_larger(export):
    blinn = export("blinn_sphere")  # n = 240
    capped = export("blinn_sphere-n128", with_material(resolve_scene("blinn_sphere"), n=128.0))
    specular = export("specular_sphere")  # n = 60
    for shading in ("flat", "gouraud", "phong"):
        image = draw(blinn, shading, "--max-shininess", "128")
        np.testing.assert_array_equal(image, draw(capped, shading))
        assert np.abs(image - draw(blinn, shading)).max() > 0.01
        np.testing.assert_array_equal(draw(specular, shading, "--max-shininess", "128"), draw(specular, shading))


def test_max_shininess_caps_the_spot_exponent_too(export):
    scene = resolve_scene("spot_floor")  # n = 20, spot exponent 4
    capped = with_material(with_lights(scene, exponent=2.0), n=2.0)
    image = draw(export("spot_floor"), "phong", "--max-shininess", "2")
    np.testing.assert_array_equal(image, draw(export("spot_floor-e2", capped), "phong"))


def test_infinite_viewer_moves_the_highlight_and_nothing_without_specular(export):
    specular = export("specular_sphere")
    local, infinite = draw(specular, "phong"), draw(specular, "phong", "--infinite-viewer")
    assert np.abs(infinite - local).max() > 0.1  # its closed form: test_provoking_vertex_colours_follow_each_switch
    matte = export("diffuse_sphere")  # ks = 0
    for shading in ("flat", "gouraud", "phong"):
        np.testing.assert_array_equal(draw(matte, shading, "--infinite-viewer"), draw(matte, shading))


def test_ungated_specular_adds_the_specular_term_only_where_the_light_is_behind_the_surface(export):
    """The specular sphere without ambient, its light moved behind it: a rim where N·L <= 0 but cos α > 0."""
    scene = with_lights(with_material(resolve_scene("specular_sphere"), ka=(0.0,) * 3), position=(4.0, 1.0, -3.0))
    scene_json = export("specular_sphere-backlit", scene)
    gated, ungated = draw(scene_json, "phong"), draw(scene_json, "phong", "--ungated-specular")
    primary = draw(export("specular_sphere-backlit-ks0", with_material(scene, ks=(0.0,) * 3)), "phong")
    lit = (primary > 0).any(axis=-1)  # N·L > 0: the diffuse term is positive (no ambient)
    assert lit.sum() > 100
    np.testing.assert_array_equal(ungated[lit], gated[lit])
    assert (gated[~lit] == 0).all()
    rim = (ungated > 0).any(axis=-1) & ~lit
    assert rim.sum() > 20


# -- flat shading by the provoking vertex ------------------------------------------------------------------------

def triangle_interiors(scene_json: Path) -> tuple[dict, np.ndarray, list[tuple[int, np.ndarray]]]:
    """The exported sphere's mesh (its JSON record), its triangles and, for each triangle facing the camera,
    the pixels whose centres lie inside it at least 1 px from its edges (a convex mesh: all visible)."""
    record = json.loads(scene_json.read_text())
    (obj,) = record["objects"]
    mesh = json.loads((scene_json.parent / obj["files"]["json"]).read_text())
    positions, triangles = np.array(mesh["positions"]), np.array(mesh["triangles"])
    width, height = record["image"]["width"], record["image"]["height"]
    clip = np.c_[positions, np.ones(len(positions))] @ np.array(record["camera"]["view_projection"]).T
    ndc = clip[:, :2] / clip[:, 3:]
    screen = np.c_[width / 2 * (1 + ndc[:, 0]), height / 2 * (1 - ndc[:, 1])]
    rows, cols = np.mgrid[0:height, 0:width]
    centres = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    eye = np.array(record["camera"]["eye"])
    interiors = []
    for index, corners in enumerate(triangles):
        a, b, c = positions[corners]
        if np.dot(np.cross(b - a, c - a), eye - (a + b + c) / 3) <= 0:
            continue
        inside = np.ones((height, width), bool)
        for p, q, other in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            edge = screen[corners[q]] - screen[corners[p]]
            normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            side = np.sign(np.dot(screen[corners[other]] - screen[corners[p]], normal))
            inside &= side * ((centres - screen[corners[p]]) @ normal) >= 1.0
        if inside.any():
            interiors.append((index, np.argwhere(inside)))
    return mesh, triangles, interiors


def vertex_colours(scene: m.Scene, mesh: dict, *, infinite_viewer: bool = False, colour_sum: str | None = None,
                   ungated_specular: bool = False, max_shininess: float = np.inf,
                   specular_model: str | None = None) -> np.ndarray:
    """The model at each vertex of the one-object ``scene``'s exported mesh, in float64 from the oracle, with
    the conventions the switches name."""
    positions, normals = np.array(mesh["positions"]), np.array(mesh["normals"])
    (obj,) = scene.objects
    material = scene.materials[obj.material]
    material = dataclasses.replace(material, n=min(material.n, max_shininess), model=specular_model or material.model)
    eye = np.asarray(scene.camera.origin)
    if infinite_viewer:  # V = unit(eye − target) at every point: an eye that far along it from each vertex
        backward = eye - np.asarray(scene.camera.target)
        eye = positions + backward / np.linalg.norm(backward)
    terms = oracle.shade(positions, normals, eye, material, scene.lights, np.asarray(scene.ambient))
    specular = terms.specular
    if ungated_specular:
        unit_normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
        view = (eye - positions) / np.linalg.norm(eye - positions, axis=-1, keepdims=True)
        specular = np.zeros_like(positions)
        for light in scene.lights:
            to_light, intensity, _ = oracle.light_at(light, positions)
            cos_theta = np.einsum("...i,...i->...", unit_normals, to_light)
            factor = oracle.specular_factor(material, unit_normals, to_light, view, cos_theta)[..., None]
            specular += np.where(factor > 0, intensity * np.asarray(material.ks) * factor, 0.0)
    primary = terms.ambient + terms.diffuse
    if colour_sum is not None:
        primary = np.clip(primary, 0.0, 1.0)
    if colour_sum == "separate-specular":
        specular = np.clip(specular, 0.0, 1.0)
    return primary + specular


def assert_triangles_take_vertex_colours(image, interiors, triangles, colours, corner: int) -> int:
    """Each listed triangle's interior is its ``corner``-th vertex's colour; returns how many triangles."""
    for index, pixels in interiors:
        expected = colours[triangles[index, corner]]
        values = image[pixels[:, 0], pixels[:, 1]]
        np.testing.assert_allclose(values, np.broadcast_to(expected, values.shape), rtol=0,
                                   atol=VERTEX * max(1.0, np.abs(expected).max()), err_msg=f"triangle {index}")
    return len(interiors)


def test_provoking_first_and_last_take_their_vertex_colour_and_differ(export):
    scene = resolve_scene("lowpoly_sphere")
    scene_json = export("lowpoly_sphere")
    mesh, triangles, interiors = triangle_interiors(scene_json)
    colours = vertex_colours(scene, mesh)
    assert len(interiors) > 15  # 20 of the sphere's 48 triangles
    first, last = draw(scene_json, "flat", "--flat", "provoking-first"), draw(scene_json, "flat", "--flat",
                                                                               "provoking-last")
    assert_triangles_take_vertex_colours(first, interiors, triangles, colours, corner=0)
    assert_triangles_take_vertex_colours(last, interiors, triangles, colours, corner=2)
    # llvmpipe honours glProvokingVertex: wherever the two vertices' colours differ, so do the two images.
    differ = [(index, pixels) for index, pixels in interiors
              if np.abs(colours[triangles[index, 0]] - colours[triangles[index, 2]]).max() > 0.01]
    assert len(differ) > 10
    for _, pixels in differ:
        assert (np.abs(first - last)[pixels[:, 0], pixels[:, 1]].max(axis=-1) > 0.005).all()


#: Lowpoly-sphere variants on which each switch matters at the vertices, the switch and the closed form's
#: keyword: under twice the light (ambient + diffuse and the specular exceed 1), from an oblique camera
#: (V differs from unit(eye − p) everywhere), lit from behind (a rim with N·L <= 0 and cos α > 0).
VERTEX_CASES = {
    "separate-specular": ("bright", ["--separate-specular"], {"colour_sum": "separate-specular"}),
    "saturate-diffuse": ("bright", ["--saturate-diffuse"], {"colour_sum": "saturate-diffuse"}),
    "infinite-viewer": ("oblique", ["--infinite-viewer"], {"infinite_viewer": True}),
    "max-shininess": ("canonical", ["--max-shininess", "10"], {"max_shininess": 10.0}),
    "ungated-specular": ("backlit", ["--ungated-specular"], {"ungated_specular": True}),
    "all at once": ("backlit", ["--specular", "blinn-phong", "--infinite-viewer", "--ungated-specular",
                                "--max-shininess", "10", "--saturate-diffuse"],
                    {"specular_model": "blinn-phong", "infinite_viewer": True, "ungated_specular": True,
                     "max_shininess": 10.0, "colour_sum": "saturate-diffuse"}),
}


def lowpoly_variant(name: str) -> m.Scene:
    scene = resolve_scene("lowpoly_sphere")
    if name == "bright":
        return with_lights(scene, intensity=(2.0,) * 3)
    if name == "oblique":
        return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, origin=(2.5, 2.0, 2.5)))
    if name == "backlit":  # the light from behind the sphere: a rim with N·L <= 0 and cos α > 0
        return with_lights(scene, direction=(0.2, -0.3, 1.0))
    return scene


@pytest.mark.parametrize("case", list(VERTEX_CASES))
def test_provoking_vertex_colours_follow_each_switch(export, case):
    variant, options, closed_form = VERTEX_CASES[case]
    scene = lowpoly_variant(variant)
    scene_json = export(f"lowpoly_sphere-{variant}", scene)
    mesh, triangles, interiors = triangle_interiors(scene_json)
    colours = vertex_colours(scene, mesh, **closed_form)
    plain = vertex_colours(scene, mesh)
    corners = triangles[[index for index, _ in interiors], 2]
    assert np.abs(colours[corners] - plain[corners]).max() > 100 * VERTEX  # it matters at the drawn vertices
    image = draw(scene_json, "flat", "--flat", "provoking-last", *options)
    assert assert_triangles_take_vertex_colours(image, interiors, triangles, colours, corner=2) > 15


# -- bad usage ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("options", [
    ["--png", "srgb"],                                   # a PNG into a .npy path
    ["--png", "gamma2.4"],
    ["--encode", "linear"],                              # linear float is the default, not an encoding
    ["--flat", "centroid"],
    ["--separate-specular", "--saturate-diffuse"],
    ["--encode", "srgb", "--png", "srgb"],
    ["--max-shininess", "-1"],
    ["--max-shininess", "nan"],
    ["--max-shininess", "many"],
])
def test_bad_switches_exit_2_with_one_line(export, tmp_path, options):
    out = tmp_path / "out.npy"
    done = subprocess.run([sys.executable, str(EXAMPLES / "moderngl_renderer.py"), str(export("teapot")), str(out),
                           *options], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr, done.stderr
    assert not out.exists()
