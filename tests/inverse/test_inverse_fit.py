"""Differentiable fitting through Mitsuba with our integrator: gradients, recovery, identifiability."""

from __future__ import annotations

import numpy as np
import pytest

from harness.inverse.fit import fit_by_rendering
from harness.inverse.study import FIT_START, FIT_TRUTH, ring

LIGHT = ring(1, 30.0, phase=2.5)[0]
# The brief's tolerances for a fit from a wrong start (relative): kd 2 %, ks 5 %, n 10 %.
BRIEF = {"kd": 0.02, "ks": 0.05, "n": 0.10}


@pytest.fixture(scope="module")
def target(sphere_renders):
    """The sphere with :data:`FIT_TRUTH` under one light, and that scene (its material is the truth)."""
    images, _ = sphere_renders.images([LIGHT], kd=np.array(FIT_TRUTH["kd"]), ks=FIT_TRUTH["ks"][0], n=FIT_TRUTH["n"])
    return images[0], sphere_renders.scene(FIT_TRUTH["kd"], FIT_TRUTH["ks"], FIT_TRUTH["n"], LIGHT)


def test_mi_render_differentiates_our_integrator_like_finite_differences(target):
    """Reverse-mode gradients of the loss through ``mi.render`` and ``phong_integrator`` are exact."""
    image, scene = target
    from harness.mitsuba.render import load

    mi_scene, _ = load(scene, variant="llvm_ad_rgb")
    import drjit as dr
    import mitsuba as mi

    params = mi.traverse(mi_scene)
    reference = mi.TensorXf(image.astype(np.float32))
    start = {"kd": mi.Color3f(0.3, 0.4, 0.5), "ks": mi.Color3f(0.2), "n": mi.Float(12.0)}

    def loss(values):
        for name, value in values.items():
            params[f"object_0.bsdf.{name}"] = value
        params.update()
        return dr.mean(dr.square(mi.render(mi_scene, params, spp=1)[..., :3] - reference), axis=None)

    for name in start:
        variable = type(start[name])(start[name])
        dr.enable_grad(variable)
        dr.backward(loss({**start, name: variable}))
        gradient = np.asarray(dr.grad(variable), dtype=np.float64).ravel()[0]
        step = 1e-3 * float(np.asarray(start[name]).ravel()[0])

        def shifted(delta, name=name):
            value = np.asarray(start[name], dtype=np.float64).ravel()
            value[0] += delta
            return float(loss({**start, name: type(start[name])(*value.tolist())}).array[0])

        central = (shifted(step) - shifted(-step)) / (2 * step)
        # float32 loss differences over a 0.1 % step: agreement to ~1e-3 relative (measured 1e-4).
        np.testing.assert_allclose(gradient, central, rtol=5e-3)


def test_levenberg_marquardt_recovers_kd_ks_n_from_a_wrong_start(target):
    image, scene = target
    fit = fit_by_rendering(image, scene, method="lm", init=FIT_START, truth=FIT_TRUTH)
    errors = fit.final_errors()
    # Noise-free target: matched to float32 rendering precision (measured 5e-8, 7e-8, 3e-8).
    assert max(errors.values()) < 1e-5
    assert fit.iterations < 15 and fit.history["loss"][-1] < 1e-12
    assert fit.undetermined() == []


def test_levenberg_marquardt_with_image_noise_meets_the_brief(target):
    image, scene = target
    noisy = image + np.random.default_rng(0).normal(scale=0.01, size=image.shape)
    fit = fit_by_rendering(noisy, scene, method="lm", init=FIT_START, truth=FIT_TRUTH)
    errors = fit.final_errors()
    # σ = 0.01 (measured: kd 0.37 %, ks 2.9 %, n 0.34 %).
    for name, tolerance in BRIEF.items():
        assert errors[name] < tolerance, (name, errors[name])


def test_fit_starting_at_zero_ks_still_finds_the_highlight(target):
    """d image / d ks is not 0 at ks = 0 in the fit's renders (it is with the per-lobe AOV calls)."""
    image, scene = target
    fit = fit_by_rendering(image, scene, method="lm", init={**FIT_START, "ks": 0.0}, truth=FIT_TRUTH)
    assert fit.final_errors()["ks"] < 1e-5  # float32 rendering, as from a non-zero start


def test_adam_descends_towards_the_truth(target):
    image, scene = target
    fit = fit_by_rendering(image, scene, method="adam", init=FIT_START, truth=FIT_TRUTH, iterations=80)
    # Adam crawls along the ks-n valley (1000 steps reach 1e-4): after 80 the loss has fallen 45x and kd is
    # within 5.4 % (measured); ks and n are still far off.
    assert fit.history["loss"][-1] < fit.history["loss"][0] / 20
    assert fit.final_errors()["kd"] < 0.1
    assert fit.values["n"] > 0 and np.all(np.asarray(fit.values["ks"]) >= 0)


def test_exponent_is_reported_undetermined_without_a_specular_term(sphere_renders):
    images, _ = sphere_renders.images([LIGHT], kd=0.6)
    scene = sphere_renders.scene(0.6, 0.0, 20.0, LIGHT)
    fit = fit_by_rendering(images[0], scene, method="lm", init={"kd": 0.3, "ks": 0.1, "n": 5.0})
    assert fit.undetermined() == ["n"]
    assert fit.sensitivity["ks"] > 0.01  # ks = 0 is determined: a highlight would show
    np.testing.assert_allclose(fit.values["kd"], 0.6, rtol=1e-5)  # float32 rendering


@pytest.mark.slow
def test_vertex_normal_fit_reduces_the_normal_error(sphere_renders):
    from harness.mitsuba.render import render_scene

    base = sphere_renders.scene(0.6, 0.0, 20.0, LIGHT)
    import dataclasses

    ball = dataclasses.replace(base.objects[0], tessellation=12)
    directions = ring(3, 35.0)
    scenes = [dataclasses.replace(sphere_renders.scene(0.6, 0.0, 20.0, d), objects=(ball,)) for d in directions]
    targets = np.stack([render_scene(s, geometry="mesh").rgb for s in scenes])
    truth = ball.triangulate().n_world
    start = truth + np.random.default_rng(0).normal(scale=0.25, size=truth.shape)
    fit = fit_by_rendering(targets, scenes, params=("normals",), geometry="mesh", init={"normals": start},
                           truth={"normals": truth}, iterations=60, learning_rates={"normals": 0.05})
    error = fit.errors["normals"]
    # Mean over the vertices that see light: 20° at the start; Adam is slow here too (measured -30 % in 60).
    assert error[-1] < 0.85 * error[0]
    assert fit.history["loss"][-1] < 0.6 * fit.history["loss"][0]


@pytest.mark.parametrize(("kwargs", "parameter"), [
    ({"params": ("kd", "gloss")}, "params"),
    ({"params": ("normals",)}, "geometry"),
    ({"params": ("normals",), "geometry": "mesh", "method": "lm"}, "method"),
    ({"method": "newton"}, "method"),
    ({"init": {"ka": 0.1}}, "init"),
    ({"init": {"n": 0.0}}, r"init\['n'\]"),
    ({"truth": {"kd": 0.5}}, "truth"),
    ({"iterations": 0}, "iterations"),
    ({"material": "gold"}, "material"),
    ({"variant": "scalar_rgb"}, "variant"),
])
def test_bad_requests_raise_value_error_naming_the_parameter(target, kwargs, parameter):
    image, scene = target
    with pytest.raises(ValueError, match=f"^{parameter}"):
        fit_by_rendering(image, scene, **kwargs)


def test_targets_must_match_the_scenes(target):
    image, scene = target
    with pytest.raises(ValueError, match="^targets:"):
        fit_by_rendering(image[:10], scene)
    with pytest.raises(ValueError, match="^targets:"):
        fit_by_rendering(np.stack([image, image]), scene)
