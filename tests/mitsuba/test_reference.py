"""The Mitsuba reference of every canonical scene equals the float64 oracle, pixel by pixel.

The oracle is evaluated at the reference's own hit points and normals (its AOVs), so this checks the
plugins' shading, lights, attenuation, spot cone, ambient term and shadow rays end to end, for the exact
analytic shapes and for the rasterizer's meshes. Every term of every pixel must lie in the error model's
interval for Mitsuba's float32 arithmetic (:mod:`harness.shading.error_model`), shadows included: a shadow ray
whose answer a float32 backend may legitimately flip (it grazes an occluder, or leaves the surface nearly
tangentially) leaves that light's terms open, and such pixels must be rare.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from harness.scene import loads
from harness.scene.catalog import CANONICAL_SCENES
from harness.shading import error_model as E
from harness.shading.visibility import uncertain_visibility

#: Shadow answers a float32 backend may flip lie within its spawn offset of an occluder's edge or of grazing:
#: a thin band. More than this share of the covered pixels would mean the uncertainty swallows the shadows.
MAX_UNCERTAIN_SHADOW_SHARE = 0.02
SCENES = Path(__file__).resolve().parents[2] / "scenes"


def small_scene(scenes_dir, name, width=64, height=48):
    text = (scenes_dir / f"{name}.toml").read_text().replace("width = 160", f"width = {width}")
    return loads(text.replace("height = 120", f"height = {height}"), scenes_dir / f"{name}.toml")


@functools.cache
def judged(name: str, geometry: str):
    """The 64×48 reference of a canonical scene, the error model's bounds at its hit points, its terms there."""
    from harness.mitsuba.render import render_scene

    scene = small_scene(SCENES, name)
    ref = render_scene(scene, geometry=geometry)
    ids = np.rint(ref.aovs["object_id"]).astype(np.int64)
    covered = ids > 0
    vis = uncertain_visibility(scene, geometry=geometry)
    bounds = E.term_bounds(scene, ref.aovs["position"][covered], ref.aovs["normal"][covered], ids[covered] - 1,
                           E.MITSUBA, visibility=vis)
    terms = np.stack([ref.aovs[t][covered] for t in ("ambient", "diffuse", "specular")], axis=1)
    return scene, ref, covered, bounds, terms


def usage(bounds: E.TermBounds, terms: np.ndarray) -> float:
    """The largest |value − oracle| as a share of what the interval allows on that side, over the values held
    to a relative precision (an interval reaching down to 0 allows a flush to 0 or a threshold's other side:
    all of its allowance, by design)."""
    normal = bounds.low > 0
    error = np.abs(terms - bounds.value)[normal]
    reach = np.where(terms >= bounds.value, bounds.high - bounds.value, bounds.value - bounds.low)[normal]
    return float((error / np.where(reach > 0, reach, np.inf)).max())


@pytest.mark.parametrize("geometry", ["analytic", "mesh"])
@pytest.mark.parametrize("name", [*CANONICAL_SCENES, "blinn_sphere"])
def test_reference_lies_in_the_error_models_interval_at_its_own_hit_points(name, geometry, record_property):
    scene, ref, covered, bounds, terms = judged(name, geometry)
    assert covered.sum() > 0.05 * covered.size
    inside = bounds.contains(terms)
    assert inside.all(), f"{(~inside.all(axis=(1, 2))).sum()} pixels outside; e.g. {terms[~inside][:3]} not in " \
        f"[{bounds.low[~inside][:3]}, {bounds.high[~inside][:3]}]"
    # The image is the sum of its terms, rounded: within the sum of the intervals.
    rounding = 1 + 2 * E.UNIT_ROUNDOFF["float32"]
    total_low, total_high = bounds.low.sum(axis=1) / rounding, bounds.high.sum(axis=1) * rounding
    assert np.all((ref.rgb[covered] >= total_low) & (ref.rgb[covered] <= total_high))
    np.testing.assert_array_equal(ref.rgb[~covered], 0.0)
    record_property("max_error_over_allowed", usage(bounds, terms))
    if any(light.shadows for light in scene.lights):
        assert bounds.threshold.mean() <= MAX_UNCERTAIN_SHADOW_SHARE, bounds.threshold.mean()


def test_the_readmes_reference_figure_is_the_largest_share_of_the_allowance_used():
    from readme_support import assert_near, stated_number

    largest = max(usage(*judged(name, geometry)[3:]) for name in CANONICAL_SCENES for geometry in ("analytic", "mesh"))
    assert_near(stated_number(r"its own hit points, using at most ([\d.]+) of the allowance"), largest)


def test_mesh_and_analytic_references_agree_where_the_sphere_is_finely_tessellated(scenes_dir):
    from harness.mitsuba.render import render_scene

    text = (scenes_dir / "diffuse_sphere.toml").read_text().replace("width = 160", "width = 64")
    text = text.replace("height = 120", "height = 48").replace('radius = 1.0', 'radius = 1.0\ntessellation = 256')
    scene = loads(text)
    exact, mesh = render_scene(scene), render_scene(scene, geometry="mesh")
    both = (exact.aovs["object_id"] > 0) & (mesh.aovs["object_id"] > 0)
    # At 256 segments the facets deviate from the sphere by < 1e-4 of its radius: shading differs by ~1e-3.
    assert np.abs(exact.rgb - mesh.rgb)[both].max() < 5e-3


def test_path_mode_geometry_aovs_come_from_pixel_centres(scenes_dir):
    from harness.mitsuba.render import render_scene

    scene = small_scene(scenes_dir, "directional_scene", 32, 24)
    path = render_scene(scene, mode="path", spp=16)
    centre = render_scene(scene)
    for name in ("object_id", "position", "normal", "depth"):
        np.testing.assert_array_equal(path.aovs[name], centre.aovs[name])
    assert not {"ambient", "diffuse", "specular"} & set(path.aovs)
