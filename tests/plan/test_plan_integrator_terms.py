"""The ``phong_integrator``'s ``terms`` switch, which the plans use: a term left out is exactly 0."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from plan_scenes import point, sphere

from harness.mitsuba.render import render_scene
from harness.mitsuba.variant import select_variant
from harness.plan import full_plan

# float32 sums of the same float32 terms, in the same order: at most one rounding apart.
RTOL = 2.0**-23


@pytest.fixture
def scene(make_scene):
    # Every term non-zero somewhere: ambient 0.1 x ka 0.5, kd 0.6, ks 0.3 under a point light.
    return make_scene(sphere(), point(position=(2.0, 4.0, 4.0), shadows=False), width=48, height=36)


@pytest.mark.parametrize("skipped", ["ambient", "diffuse", "specular"])
def test_skipped_term_is_zero_and_the_image_is_the_sum_of_the_others(scene, skipped):
    full = render_scene(scene)
    assert all((full.aovs[t] > 0).any() for t in ("ambient", "diffuse", "specular"))
    without = render_scene(scene, plan=replace(full_plan(scene), **{skipped: False}))
    np.testing.assert_array_equal(without.aovs[skipped], 0.0)
    kept = [t for t in ("ambient", "diffuse", "specular") if t != skipped]
    for term in kept:
        np.testing.assert_array_equal(without.aovs[term], full.aovs[term])
    np.testing.assert_allclose(without.rgb, full.aovs[kept[0]] + full.aovs[kept[1]], rtol=RTOL, atol=0)


def test_no_terms_render_black(scene):
    plan = replace(full_plan(scene), ambient=False, diffuse=False, specular=False)
    np.testing.assert_array_equal(render_scene(scene, plan=plan).rgb, 0.0)


def _integrator(**params):
    from harness.plugins.loading import load_dict

    select_variant("auto")
    return load_dict({"type": "phong_integrator", **params})


@pytest.mark.parametrize(("params", "message"), [
    ({"terms": "ambient,glow"},
     "phong_integrator: parameter 'terms' must list terms out of ambient, diffuse, specular; got 'glow'"),
    ({"terms": "diffuse,diffuse"}, "phong_integrator: parameter 'terms' names a term twice"),
    ({"terms": 3}, "phong_integrator: parameter 'terms' must be a string"),
    ({"terms": "diffuse", "mode": "path"},
     "phong_integrator: parameter 'terms' applies to mode 'direct' only"),
])
def test_bad_terms_are_rejected_with_the_parameter_named(params, message):
    with pytest.raises(ValueError, match=message):
        _integrator(**params)


def test_terms_are_listed_in_the_model_order():
    assert "terms='ambient,specular'" in str(_integrator(terms=" specular , ambient"))
