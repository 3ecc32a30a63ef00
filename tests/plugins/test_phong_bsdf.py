"""The ``phong`` BSDF: closed forms in float64, sampling (chi-square), energy, reciprocity, attributes."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from harness.shading import error_model as E

U32 = E.UNIT_ROUNDOFF["float32"]
#: The BSDF's own roundings on top of the error model's cosⁿα (:func:`harness.shading.error_model.
#: local_specular_bounds`): kd·cosθ, ks·s and their sum (3); normalized mode adds 1/π, (n + 2)/(2π) and the
#: product with cosθ (3 more), with kd and ks rounded to float32 (1).
BSDF_ULPS = {"classic": 4.0, "normalized": 7.0}
#: Values the BSDF computes from float32 inputs by a few float32 operations (a pdf, a sample's weight, a norm).
RTOL = 16 * U32
#: Ours against Mitsuba's ``diffuse``: the same float32 operations, perhaps in another order.
SAME_OPERATIONS = dict(rtol=8 * U32, atol=2 * U32)

KD, KS = (0.5, 0.4, 0.3), (0.3, 0.35, 0.4)


def phong(**params) -> mi.BSDF:
    params = {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}
    return mi.load_dict({"type": "phong", **params})


def random_directions(rng: np.random.Generator, count: int, upper: bool = False) -> np.ndarray:
    """Unit vectors, rounded to float32 (what Mitsuba receives) and returned in float64."""
    v = rng.normal(size=(count, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    if upper:
        v[:, 2] = np.abs(v[:, 2])
    return v.astype(np.float32).astype(np.float64)


def count_for_variant(count: int) -> int:
    """Fewer directions in scalar variants, which call Python once per direction."""
    return count if dr.is_jit_v(mi.Float) else max(count // 50, 20)


def to_numpy(value) -> np.ndarray:
    """A Dr.Jit value as float64: JIT vectors ``(3, N)`` become ``(N, 3)``."""
    array = np.asarray(value, dtype=np.float64)
    return array.T if dr.is_jit_v(mi.Float) and array.ndim == 2 else array


def call(bsdf, method: str, wi: np.ndarray, wo: np.ndarray, ctx=None) -> np.ndarray:
    """``bsdf.<method>(ctx, si, wo)`` for arrays of local directions: ``(N, 3)`` spectra or ``(N,)``."""
    ctx = ctx or mi.BSDFContext()
    if dr.is_jit_v(mi.Float):
        si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
        si.wi = mi.Vector3f(*wi.T)
        return to_numpy(getattr(bsdf, method)(ctx, si, mi.Vector3f(*wo.T)))
    values = []
    for a, b in zip(wi, wo, strict=True):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*a)
        values.append(np.asarray(getattr(bsdf, method)(ctx, si, mi.Vector3f(*b)), dtype=np.float64))
    return np.array(values)


def specular_factor(wi: np.ndarray, wo: np.ndarray, n: float) -> np.ndarray:
    """float64 ``cos^n(alpha)`` with ``cos(alpha) = R(wo).wi``; 0 where ``cos(alpha) <= 0``."""
    mirrored = wo * np.array([-1.0, -1.0, 1.0])
    h = np.sum((mirrored - wi) ** 2, axis=-1) / 2  # 1 - cos(alpha) without cancellation
    positive = h < 1
    return np.where(positive, np.exp(n * np.log1p(-np.where(positive, h, 0))), 0.0)


def assert_in_model(values, wi, wo, kd=KD, ks=KS, n=20.0, mode="classic", closed_form=None):
    """``eval`` (N, 3) and a test's own ``closed_form`` within the error model's bounds of the BSDF's value."""
    s_low, s_high, _ = E.local_specular_bounds(wi, wo, n)
    cos_theta = np.where(wo[:, 2:3] > 0, wo[:, 2:3], 0.0)
    if mode == "classic":
        diffuse, specular = np.multiply(kd, cos_theta), np.asarray(ks, dtype=np.float64)
    else:
        diffuse, specular = np.multiply(kd, cos_theta) / np.pi, np.multiply(ks, (n + 2) / (2 * np.pi)) * cos_theta
    slack = 1 + BSDF_ULPS[mode] * U32
    low = (diffuse + specular * s_low[:, None]) / slack
    high = (diffuse + specular * s_high[:, None]) * slack
    assert np.all((low <= values) & (values <= high)), "BSDF value outside the error model"
    if closed_form is not None:
        assert np.all((low <= closed_form) & (closed_form <= high)), "closed form outside the error model"


def classic_closed_form(wi, wo, kd=KD, ks=KS, n=20.0) -> np.ndarray:
    cos_theta = wo[:, 2:3]
    value = np.multiply(kd, cos_theta) + np.multiply(ks, specular_factor(wi, wo, n)[:, None])
    return np.where(cos_theta > 0, value, 0.0)


def normalized_closed_form(wi, wo, kd=KD, ks=KS, n=20.0) -> np.ndarray:
    cos_theta = wo[:, 2:3]
    brdf = np.divide(kd, np.pi) + np.multiply(ks, (n + 2) / (2 * np.pi)) * specular_factor(wi, wo, n)[:, None]
    return np.where(cos_theta > 0, brdf * cos_theta, 0.0)


def test_classic_eval_matches_closed_form_at_random_directions(variant):
    rng = np.random.default_rng(1)
    count = count_for_variant(4000)
    wi, wo = random_directions(rng, count), random_directions(rng, count)  # no condition on N.V
    values = call(phong(kd=KD, ks=KS, n=20.0), "eval", wi, wo)
    assert_in_model(values, wi, wo, closed_form=classic_closed_form(wi, wo))
    assert (values[:, 0] > 0).sum() > count // 3


def test_normalized_eval_matches_closed_form_at_random_directions(variant):
    rng = np.random.default_rng(2)
    count = count_for_variant(4000)
    wi, wo = random_directions(rng, count), random_directions(rng, count)
    values = call(phong(kd=KD, ks=(0.3, 0.3, 0.3), n=50.0, mode="normalized"), "eval", wi, wo)
    assert_in_model(values, wi, wo, ks=(0.3,) * 3, n=50.0, mode="normalized",
                    closed_form=normalized_closed_form(wi, wo, ks=(0.3,) * 3, n=50.0))


@pytest.mark.parametrize("mode", ["classic", "normalized"])
def test_eval_and_pdf_are_zero_when_the_light_is_below_the_horizon(variant, mode):
    rng = np.random.default_rng(3)
    count = count_for_variant(1000)
    wi = random_directions(rng, count, upper=True)
    wo = random_directions(rng, count, upper=True) * np.array([1, 1, -1])
    wo[:10] = np.array([1.0, 0.0, 0.0])  # exactly on the horizon
    bsdf = phong(kd=KD, ks=(0.3,) * 3, n=0.0, mode=mode)  # n = 0: s = 1 wherever cos(alpha) > 0
    np.testing.assert_array_equal(call(bsdf, "eval", wi, wo), 0.0)
    np.testing.assert_array_equal(call(bsdf, "pdf", wi, wo), 0.0)


def test_huge_exponent_is_finite_and_matches_the_stable_formula(variant):
    """n = 1e6: the lobe is ~1e-3 rad wide, so probe directions within a few 1e-3 rad of the mirror."""
    n = 1e6
    rng = np.random.default_rng(4)
    count = count_for_variant(2000)
    wi = random_directions(rng, count, upper=True)
    wi[:, 2] += 0.2
    wi /= np.linalg.norm(wi, axis=-1, keepdims=True)
    mirrored = wi * np.array([-1.0, -1.0, 1.0])
    wo = mirrored + rng.normal(scale=2e-3, size=wi.shape)
    wo = (wo / np.linalg.norm(wo, axis=-1, keepdims=True)).astype(np.float32).astype(np.float64)
    wi = wi.astype(np.float32).astype(np.float64)
    values = call(phong(kd=0.0, ks=1.0, n=n), "eval", wi, wo)[:, 0]
    expected = specular_factor(wi, wo, n)
    assert np.isfinite(values).all()
    assert ((expected > 1e-3) & (expected < 0.999)).sum() > count // 4  # the probes resolve the lobe
    assert_in_model(values[:, None], wi, wo, kd=(0.0,), ks=(1.0,), n=n, closed_form=expected[:, None])


def test_exponent_zero_gives_one_on_the_lobe_hemisphere(variant):
    rng = np.random.default_rng(5)
    count = count_for_variant(1000)
    wi, wo = random_directions(rng, count), random_directions(rng, count, upper=True)
    values = call(phong(kd=0.0, ks=1.0, n=0.0), "eval", wi, wo)[:, 0]
    cos_alpha = np.sum(wo * np.array([-1.0, -1.0, 1.0]) * wi, axis=-1)
    np.testing.assert_array_equal(values, np.where(cos_alpha > 0, 1.0, 0.0))


def test_grazing_light_gives_finite_values_continuous_with_the_formula(variant):
    grazing = np.array([[np.sqrt(1 - 1e-12), 0.0, 1e-6], [0.0, np.sqrt(1 - 1e-8), 1e-4]])
    wo = grazing.astype(np.float32).astype(np.float64)
    wi = np.array([[-0.6, 0.0, 0.8], [0.0, -1.0, 0.0]]).astype(np.float32).astype(np.float64)
    bsdf = phong(kd=KD, ks=KS, n=3.0)
    values = call(bsdf, "eval", wi, wo)
    assert np.isfinite(values).all()
    assert_in_model(values, wi, wo, n=3.0, closed_form=classic_closed_form(wi, wo, n=3.0))


def test_components_evaluate_the_diffuse_and_specular_terms_separately(variant):
    rng = np.random.default_rng(6)
    count = count_for_variant(500)
    wi, wo = random_directions(rng, count, upper=True), random_directions(rng, count, upper=True)
    bsdf = phong(kd=KD, ks=KS, n=5.0)
    diffuse, specular = mi.BSDFContext(), mi.BSDFContext()
    diffuse.component, specular.component = 0, 1
    assert_in_model(call(bsdf, "eval", wi, wo, diffuse), wi, wo, ks=(0, 0, 0), n=5.0,
                    closed_form=classic_closed_form(wi, wo, ks=(0, 0, 0)))
    assert_in_model(call(bsdf, "eval", wi, wo, specular), wi, wo, kd=(0, 0, 0), n=5.0,
                    closed_form=classic_closed_form(wi, wo, kd=(0, 0, 0), n=5.0))
    by_type = mi.BSDFContext(mi.TransportMode.Radiance, +mi.BSDFFlags.Glossy)
    np.testing.assert_array_equal(call(bsdf, "eval", wi, wo, by_type), call(bsdf, "eval", wi, wo, specular))
    assert bsdf.component_count() == 2
    assert bsdf.flags(0) == mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
    assert bsdf.flags(1) == mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide


def sample_directions(bsdf, wi: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``bsdf.sample`` at incident directions ``wi`` (N, 3) with samples ``u`` (N, 3): (wo, pdf, weight)."""
    ctx = mi.BSDFContext()
    if dr.is_jit_v(mi.Float):
        si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
        si.wi = mi.Vector3f(*wi.T)
        bs, weight = bsdf.sample(ctx, si, mi.Float(u[:, 0]), mi.Point2f(u[:, 1], u[:, 2]))
        return tuple(to_numpy(x) for x in (bs.wo, bs.pdf, weight))
    samples = []
    for a, s in zip(wi, u, strict=True):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*a)
        bs, w = bsdf.sample(ctx, si, float(s[0]), mi.Point2f(*s[1:]))
        samples.append((np.asarray(bs.wo), bs.pdf, np.asarray(w)))
    return tuple(np.array(x, dtype=np.float64) for x in zip(*samples, strict=True))


@pytest.mark.parametrize("mode", ["classic", "normalized"])
def test_sample_returns_eval_over_pdf_and_the_pdf_of_its_direction(variant, mode):
    rng = np.random.default_rng(7)
    count = count_for_variant(1000)
    bsdf = phong(kd=(0.3,) * 3, ks=(0.6,) * 3, n=10.0, mode=mode)
    wi = random_directions(rng, count, upper=True)
    u = rng.random((count, 3)).astype(np.float32)
    wo, pdf, weight = sample_directions(bsdf, wi, u)
    valid = pdf > 0
    assert valid.mean() > 0.8  # only specular samples below the surface are rejected
    np.testing.assert_allclose(np.linalg.norm(wo, axis=-1), 1.0, rtol=RTOL)
    np.testing.assert_allclose(pdf, call(bsdf, "pdf", wi, wo), rtol=RTOL)
    expected = call(bsdf, "eval", wi, wo)[valid] / pdf[valid, None]
    np.testing.assert_allclose(weight[valid], expected, rtol=RTOL)
    np.testing.assert_array_equal(weight[~valid], 0.0)


@pytest.mark.parametrize("mode", ["classic", "normalized"])
@pytest.mark.parametrize(("n", "ires"), [(1.0, 4), (10.0, 8), (100.0, 24)])
def test_sampling_matches_pdf_chi_square(jit_variant, mode, n, ires):
    """Histogram of ``sample`` vs the integral of ``pdf`` (Mitsuba's chi-square test, 1 % level).

    Narrow lobes need a finer ``ires`` (the pdf integration's sub-samples per cell).
    """
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    extra = {"type": "phong", "kd": 0.3, "ks": 0.6, "n": n, "mode": mode}
    wi = dr.normalize(mi.ScalarVector3f(0.5, -0.3, 1.0))
    sample_func, pdf_func = BSDFAdapter("phong", extra, wi=wi)
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func, sample_dim=3,
                         res=101, ires=ires)
    assert test.run(significance_level=0.01, test_count=6, quiet=True), test.messages


def sample_weights(bsdf, wi, count: int, seed: int) -> np.ndarray:
    """Weights of ``count`` samples at incident direction ``wi`` (JIT variant)."""
    rng = mi.PCG32(size=count, initstate=seed)
    si = dr.zeros(mi.SurfaceInteraction3f, count)
    si.wi = mi.Vector3f(*(float(c) for c in wi))
    _, weight = bsdf.sample(mi.BSDFContext(), si, rng.next_float32(), mi.Point2f(rng.next_float32(),
                                                                                   rng.next_float32()))
    return to_numpy(weight)


def test_normalized_albedo_is_kd_plus_ks_at_normal_incidence_and_never_more(jit_variant):
    """At normal incidence the lobe is centred on N and integrates to exactly ``kd + ks``; away from it
    part of the lobe falls below the surface. Monte Carlo over 2^20 samples, checked to 5 sigma."""
    kd, ks, count = 0.3, 0.7, 2**20
    bsdf = phong(kd=kd, ks=ks, n=20.0, mode="normalized")
    for k, theta in enumerate(np.radians([0.0, 30.0, 60.0, 85.0])):
        wi = np.array([np.sin(theta), 0.0, np.cos(theta)])
        weights = sample_weights(bsdf, wi, count, seed=k)[:, 0]
        albedo, sigma = weights.mean(), weights.std() / np.sqrt(count)
        if theta == 0:
            assert abs(albedo - (kd + ks)) < 5 * sigma + 1e-6
        assert albedo < kd + ks + 5 * sigma
    assert albedo < 0.95 * (kd + ks)  # at 85 degrees much of the lobe is below the horizon


@pytest.mark.parametrize(("model", "seed"), [("phong", 8), ("blinn-phong", 18)])
def test_normalized_brdf_is_reciprocal(variant, model, seed):
    rng = np.random.default_rng(seed)
    count = count_for_variant(2000)
    a, b = random_directions(rng, count, upper=True), random_directions(rng, count, upper=True)
    bsdf = phong(kd=KD, ks=(0.4,) * 3, n=30.0, mode="normalized", model=model)
    forward = call(bsdf, "eval", a, b) / b[:, 2:3]
    backward = call(bsdf, "eval", b, a) / a[:, 2:3]
    np.testing.assert_allclose(forward, backward, rtol=RTOL)


def test_classic_with_kd_r_over_pi_evaluates_like_builtin_diffuse(variant):
    rng = np.random.default_rng(9)
    count = count_for_variant(1000)
    wi, wo = random_directions(rng, count, upper=True), random_directions(rng, count)
    reflectance = np.array([0.3, 0.5, 0.7])
    ours = call(phong(kd=tuple(reflectance / np.pi), ks=0.0), "eval", wi, wo)
    theirs = call(mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": list(reflectance)}}),
                  "eval", wi, wo)
    np.testing.assert_allclose(ours, theirs, **SAME_OPERATIONS)


def test_classic_with_kd_r_over_pi_renders_like_builtin_diffuse_under_direct(variant, camera, render_image):
    reflectance = [0.3, 0.5, 0.7]
    scenes = []
    for bsdf in ({"type": "phong", "kd": list(np.divide(reflectance, np.pi)), "ks": 0.0},
                 {"type": "diffuse", "reflectance": {"type": "rgb", "value": reflectance}}):
        scenes.append({"type": "scene", "sensor": camera.sensor(), "integrator": {"type": "direct"},
                       "sphere": {"type": "sphere", "bsdf": bsdf},
                       "light": {"type": "point", "position": [1.0, -2.0, 2.0], "intensity": 8.0}})
    ours, theirs = (render_image(scene) for scene in scenes)
    assert (theirs > 0).mean() > 0.1
    np.testing.assert_allclose(ours, theirs, **SAME_OPERATIONS)


def test_attributes_return_ka_kd_ks_n_and_object_id(variant):
    bsdf = phong(ka=(0.1, 0.2, 0.3), kd=KD, ks=KS, n=7.0, object_id=5)
    si = dr.zeros(mi.SurfaceInteraction3f)
    for name, value in (("ka", (0.1, 0.2, 0.3)), ("kd", KD), ("ks", KS)):
        assert dr.all(bsdf.has_attribute(name))
        np.testing.assert_allclose(np.ravel(bsdf.eval_attribute_3(name, si)), value, rtol=U32)  # stored as float32
        np.testing.assert_allclose(np.ravel(bsdf.eval_attribute(name, si)), value, rtol=U32)
    np.testing.assert_array_equal(np.ravel(bsdf.eval_attribute_1("object_id", si)), 5.0)
    np.testing.assert_array_equal(np.ravel(bsdf.eval_attribute_1("n", si)), 7.0)
    assert not dr.any(bsdf.has_attribute("roughness"))
    np.testing.assert_array_equal(np.ravel(bsdf.eval_attribute_3("roughness", si)), 0.0)


def test_attributes_dispatch_per_lane_through_bsdf_pointers(jit_variant):
    """What the integrator relies on: ``si.bsdf().eval_attribute_3/1`` reaches the Python overrides."""
    first = phong(ka=(0.1, 0.2, 0.3), object_id=2)
    second = phong(ka=(0.7, 0.8, 0.9), object_id=9)
    builtin = mi.load_dict({"type": "diffuse"})
    lanes = mi.UInt32(0, 1, 2, 1, 0)
    pointers = dr.select(lanes == 0, mi.BSDFPtr(first), dr.select(lanes == 1, mi.BSDFPtr(second),
                                                                   mi.BSDFPtr(builtin)))
    si = dr.zeros(mi.SurfaceInteraction3f, 5)
    ka = to_numpy(pointers.eval_attribute_3("ka", si, True))
    object_id = to_numpy(pointers.eval_attribute_1("object_id", si, True))
    table_ka = np.array([[0.1, 0.2, 0.3], [0.7, 0.8, 0.9], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(ka, table_ka[[0, 1, 2, 1, 0]], rtol=U32)  # stored as float32
    np.testing.assert_array_equal(object_id, [2.0, 9.0, 0.0, 9.0, 2.0])


def test_traverse_exposes_the_parameters_and_applies_updates(variant):
    bsdf = phong(kd=KD, ks=KS, n=20.0)
    params = mi.traverse(bsdf)
    assert set(params.keys()) == {"ka", "kd", "ks", "n", "object_id"}
    params["n"] = 5.0
    params["kd"] = mi.Color3f(0.2, 0.2, 0.2)
    params.update()
    rng = np.random.default_rng(10)
    wi, wo = random_directions(rng, 30, upper=True), random_directions(rng, 30, upper=True)
    assert_in_model(call(bsdf, "eval", wi, wo), wi, wo, kd=(0.2,) * 3, n=5.0,
                    closed_form=classic_closed_form(wi, wo, kd=(0.2,) * 3, n=5.0))
    with pytest.raises(ValueError, match="'n'"):
        params["n"] = -1.0
        params.update()
