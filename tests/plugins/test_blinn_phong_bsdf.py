"""The ``phong`` BSDF with ``model = "blinn-phong"``: closed forms in float64, the undefined half vector, huge
exponents, sampling (chi-square), energy (a float64 quadrature and Monte Carlo), reciprocity, the parameter."""

from __future__ import annotations

import mitsuba as mi
import numpy as np
import pytest
from test_phong_bsdf import (
    KD,
    KS,
    RTOL,
    U32,
    assert_in_model,
    call,
    classic_closed_form,
    count_for_variant,
    phong,
    random_directions,
    sample_directions,
    sample_weights,
)

import harness.plugins.loading
from harness.shading import error_model as E

#: The BSDF's roundings after cos^n(beta) (the error model's power_interval): classic as for Phong (kd cos(theta),
#: ks s and their sum, 4); normalized adds 1/pi and C(n) = (n + 2)/(8 pi) (n + 4)/(2^(-n/2) + n) (two sums, the
#: constant and its product, exp2 (a few ulps), the sum with n, the quotient and the product: 9), ks C(n) and the
#: products with cos(theta) (3), with kd and ks rounded to float32 (1).
BLINN_ULPS = {"classic": 4.0, "normalized": 17.0}
#: A float32 number computed by a dozen operations (C(n) and the sums around it).
C_RTOL = 16 * U32


def blinn(**params) -> mi.BSDF:
    return phong(model="blinn-phong", **params)


def normalization(n: float) -> float:
    """float64 ``C(n) = (n + 2)(n + 4) / (8 pi (2^(-n/2) + n))``."""
    return (n + 2) / (8 * np.pi) * (n + 4) / (2.0 ** (-n / 2) + n)


def half_h(wi: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float64 ``1 - cos(beta) = |N - H|^2 / 2`` with ``H = unit(wi + wo)``, and where ``H`` exists."""
    total = wi + wo
    length = np.linalg.norm(total, axis=-1, keepdims=True)
    defined = length[:, 0] > 0
    half = total / np.where(length > 0, length, 1.0)
    h = (half[:, 0] ** 2 + half[:, 1] ** 2 + (1 - half[:, 2]) ** 2) / 2
    return np.where(defined, h, 1.0), defined


def blinn_factor(wi: np.ndarray, wo: np.ndarray, n: float) -> np.ndarray:
    """float64 ``cos^n(beta)``; 0 where ``cos(beta) <= 0`` or ``wi + wo = 0``."""
    h, _ = half_h(wi, wo)
    positive = h < 1
    return np.where(positive, np.exp(n * np.log1p(-np.where(positive, h, 0.0))), 0.0)


def blinn_bounds(wi: np.ndarray, wo: np.ndarray, n: float) -> tuple[np.ndarray, np.ndarray]:
    """The interval of the BSDF's float32 ``cos^n(beta)``: the error model's
    (:func:`harness.shading.error_model.local_specular_bounds` with the Blinn-Phong term)."""
    low, high, _ = E.local_specular_bounds(wi, wo, n, E.MITSUBA, model="blinn-phong")
    return low, high


def blinn_closed_form(wi, wo, kd=KD, ks=KS, n=20.0, mode="classic") -> np.ndarray:
    cos_theta = wo[:, 2:3]
    s = blinn_factor(wi, wo, n)[:, None]
    if mode == "classic":
        value = np.multiply(kd, cos_theta) + np.multiply(ks, s)
    else:
        value = (np.divide(kd, np.pi) + np.multiply(ks, normalization(n)) * s) * cos_theta
    return np.where(cos_theta > 0, value, 0.0)


def assert_in_blinn_model(values, wi, wo, kd=KD, ks=KS, n=20.0, mode="classic", closed_form=None):
    s_low, s_high = blinn_bounds(wi, wo, n)
    cos_theta = np.where(wo[:, 2:3] > 0, wo[:, 2:3], 0.0)
    if mode == "classic":
        diffuse, specular = np.multiply(kd, cos_theta), np.asarray(ks, dtype=np.float64)
    else:
        diffuse, specular = np.multiply(kd, cos_theta) / np.pi, np.multiply(ks, normalization(n)) * cos_theta
    slack = 1 + BLINN_ULPS[mode] * U32
    low = (diffuse + specular * s_low[:, None]) / slack
    high = (diffuse + specular * s_high[:, None]) * slack
    assert np.all((low <= values) & (values <= high)), "BSDF value outside the error model"
    if closed_form is not None:
        assert np.all((low <= closed_form) & (closed_form <= high)), "closed form outside the error model"


@pytest.mark.parametrize(("mode", "n", "seed"), [("classic", 20.0, 11), ("classic", 0.5, 12),
                                                 ("normalized", 50.0, 13), ("normalized", 1.0, 14)])
def test_blinn_phong_eval_matches_closed_form_at_random_directions(variant, mode, n, seed):
    rng = np.random.default_rng(seed)
    count = count_for_variant(4000)
    wi, wo = random_directions(rng, count), random_directions(rng, count)  # no condition on N.V
    ks = KS if mode == "classic" else (0.3,) * 3
    values = call(blinn(kd=KD, ks=ks, n=n, mode=mode), "eval", wi, wo)
    assert_in_blinn_model(values, wi, wo, ks=ks, n=n, mode=mode,
                          closed_form=blinn_closed_form(wi, wo, ks=ks, n=n, mode=mode))
    specular = blinn_factor(wi, wo, n)
    assert ((specular > 1e-3) & (specular < 0.999)).sum() > count // 20  # the directions resolve the lobe


@pytest.mark.parametrize("mode", ["classic", "normalized"])
@pytest.mark.parametrize("n", [0.0, 10.0])
def test_blinn_phong_is_zero_where_the_half_vector_is_undefined(variant, mode, n):
    """wi = -wo (wo above the horizon, so wi below): no half vector, no specular term and no NaN; n = 0 would
    otherwise give s = 1. Directions one float32 ulp away from that have a half vector and stay finite."""
    rng = np.random.default_rng(15)
    count = count_for_variant(1000)
    wo = random_directions(rng, count, upper=True)
    wi = -wo
    specular_only = blinn(kd=0.0, ks=(0.3,) * 3, n=n, mode=mode)
    np.testing.assert_array_equal(call(specular_only, "eval", wi, wo), 0.0)
    np.testing.assert_array_equal(call(specular_only, "pdf", wi, wo), 0.0)
    both = blinn(kd=KD, ks=(0.3,) * 3, n=n, mode=mode)
    p_diffuse = np.mean(KD) / (np.mean(KD) + 0.3)  # the diffuse lobe's probability
    diffuse = mi.BSDFContext()
    diffuse.component = 0
    np.testing.assert_array_equal(call(both, "eval", wi, wo), call(both, "eval", wi, wo, diffuse))
    np.testing.assert_allclose(call(both, "pdf", wi, wo), call(both, "pdf", wi, wo, diffuse) * p_diffuse, rtol=RTOL)
    nearly = np.nextafter(wi.astype(np.float32), np.float32(0)).astype(np.float64)  # |wi + wo| ~ 1e-7
    for method in ("eval", "pdf"):
        assert np.isfinite(call(both, method, nearly, wo)).all()


def test_blinn_phong_huge_exponent_is_finite(variant):
    """n = 1e6: the lobe is ~1e-3 rad wide in beta, so probe half vectors within a few 1e-3 rad of N; at the
    largest float32 exponents C(n) ~ n/(8 pi) and (n + 1)/(2 pi) stay finite and s = 1 at H = N exactly."""
    n = 1e6
    rng = np.random.default_rng(16)
    count = count_for_variant(2000)
    wi = random_directions(rng, count, upper=True)
    wi[:, 2] += 0.2
    wi /= np.linalg.norm(wi, axis=-1, keepdims=True)
    half = np.array([0.0, 0.0, 1.0]) + rng.normal(scale=1.5e-3, size=wi.shape)
    half /= np.linalg.norm(half, axis=-1, keepdims=True)
    wo = 2 * np.sum(wi * half, axis=-1, keepdims=True) * half - wi
    wo = (wo / np.linalg.norm(wo, axis=-1, keepdims=True)).astype(np.float32).astype(np.float64)
    wi = wi.astype(np.float32).astype(np.float64)
    values = call(blinn(kd=0.0, ks=1.0, n=n), "eval", wi, wo)[:, 0]
    expected = blinn_factor(wi, wo, n)
    assert np.isfinite(values).all()
    assert ((expected > 1e-3) & (expected < 0.999)).sum() > count // 4  # the probes resolve the lobe
    assert_in_blinn_model(values[:, None], wi, wo, kd=(0.0,), ks=(1.0,), n=n, closed_form=expected[:, None])

    normal = np.array([[0.0, 0.0, 1.0]])
    others = random_directions(rng, count_for_variant(500))
    for huge in (1e30, 3e38):
        bsdf = blinn(kd=0.2, ks=0.8, n=huge, mode="normalized")
        for method in ("eval", "pdf"):
            assert np.isfinite(call(bsdf, method, others, others[::-1])).all()
        peak = call(bsdf, "eval", normal, normal)[0, 0]
        np.testing.assert_allclose(peak, 0.2 / np.pi + 0.8 * normalization(huge), rtol=C_RTOL)
        assert np.isfinite(call(bsdf, "pdf", normal, normal)).all()


@pytest.mark.parametrize("mode", ["classic", "normalized"])
@pytest.mark.parametrize(("n", "ires"), [(1.0, 4), (10.0, 8), (200.0, 24)])
@pytest.mark.parametrize("theta", [0.0, 45.0, 80.0, 120.0])
def test_blinn_phong_sampling_matches_pdf_chi_square(jit_variant, mode, n, ires, theta):
    """Histogram of ``sample`` vs the integral of ``pdf`` (Mitsuba's chi-square test, 1 % level), from normal to
    grazing incidence and from below the surface (where rejected half vectors would otherwise land above it).

    Narrow lobes need a finer ``ires`` (the pdf integration's sub-samples per cell), and so do incidences below the
    surface: there the pdf has an integrable 1/|wi + wo| peak at wo = -wi (where wi.H -> 0).
    """
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    ires = max(ires, 32) if theta > 90 else ires
    extra = {"type": "phong", "model": "blinn-phong", "kd": 0.3, "ks": 0.6, "n": n, "mode": mode}
    angle = np.radians(theta)
    wi = mi.ScalarVector3f(np.sin(angle) * 0.8, np.sin(angle) * -0.6, np.cos(angle))
    sample_func, pdf_func = BSDFAdapter("phong", extra, wi=wi)
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func, sample_dim=3,
                         res=101, ires=ires)
    assert test.run(significance_level=0.01, test_count=24, quiet=True), test.messages


@pytest.mark.parametrize("mode", ["classic", "normalized"])
def test_blinn_phong_sample_returns_eval_over_pdf(variant, mode):
    """Incident directions on the whole sphere; samples are valid (pdf > 0) except specular ones below the surface
    or from a half vector facing away from wi, and invalid ones have weight 0."""
    rng = np.random.default_rng(17)
    count = count_for_variant(2000)
    bsdf = blinn(kd=(0.3,) * 3, ks=(0.6,) * 3, n=10.0, mode=mode)
    wi = random_directions(rng, count)
    u = rng.random((count, 3)).astype(np.float32)
    wo, pdf, weight = sample_directions(bsdf, wi, u)
    assert np.isfinite(wo).all() and np.isfinite(pdf).all() and np.isfinite(weight).all()
    valid = pdf > 0
    upper = wi[:, 2] > 0
    assert valid[upper].mean() > 0.8  # only specular samples below the surface are rejected
    assert valid[~upper].mean() > 0.25  # diffuse samples (1/3), and specular ones whose half vector faces wi
    np.testing.assert_allclose(np.linalg.norm(wo, axis=-1), 1.0, rtol=RTOL)
    np.testing.assert_allclose(pdf[valid], call(bsdf, "pdf", wi, wo)[valid], rtol=RTOL)
    np.testing.assert_array_equal(call(bsdf, "pdf", wi, wo)[upper & ~valid], 0.0)  # rejected: below the surface
    expected = call(bsdf, "eval", wi, wo)[valid] / pdf[valid, None]
    np.testing.assert_allclose(weight[valid], expected, rtol=RTOL)
    np.testing.assert_array_equal(weight[~valid], 0.0)


def albedo_quadrature(n: float, theta: float, points: int = 48, panels: int = 24) -> float:
    """float64 directional albedo ``int C(n) cos^n(beta) cos(theta_o) dwo`` of the normalized specular lobe.

    In the half-vector domain (``dwo = 4 (wi.H) dH``, ``cos(theta_o) = 2 (wi.H)(N.H) - cos(theta_i)``) the
    integrand is a quadratic in ``d = wi.H = a cos(phi) + b`` (``a = sin(theta_i) sin(beta)``, ``b = cos(theta_i)
    cos(beta)``) over the arc ``d > cos(theta_i)/(2 cos(beta))`` (there wo is above the surface and wi.H > 0), so the
    phi integral is closed form; beta is integrated by Gauss-Legendre on panels split where the arc becomes the
    full circle or empty (beta = 45 deg -/+ theta_i/2), graded towards the panel ends.
    """
    ci, si = np.cos(theta), np.sin(theta)
    top = np.pi / 2 if n == 0 else min(np.pi / 2, 15 / np.sqrt(n))  # cos^n(beta) < e^-112 beyond
    edges = np.unique(np.clip([0.0, np.pi / 4 - theta / 2, np.pi / 4 + theta / 2, top], 0.0, top))
    x, w = np.polynomial.legendre.leggauss(points)
    t = np.linspace(0.0, 1.0, panels + 1)
    grade = (1 - np.cos(np.pi * t)) / 2  # panels shrink towards each piece's ends
    total = 0.0
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        cuts = lo + (hi - lo) * grade
        for p0, p1 in zip(cuts[:-1], cuts[1:], strict=True):
            beta = (x + 1) / 2 * (p1 - p0) + p0
            cb, sb = np.cos(beta), np.sin(beta)
            a, b = si * sb, ci * cb
            rim = ci / (2 * cb)
            with np.errstate(divide="ignore", invalid="ignore"):
                c = np.where(a > 0, (rim - b) / np.where(a > 0, a, 1.0), np.where(b > rim, -np.inf, np.inf))
            arc = np.arccos(np.clip(c, -1.0, 1.0))
            i0, i1, i2 = 2 * arc, 2 * np.sin(arc), arc + np.sin(arc) * np.cos(arc)  # int cos^k(phi), k = 0, 1, 2
            ring = 8 * cb * (a * a * i2 + 2 * a * b * i1 + b * b * i0) - 4 * ci * (a * i1 + b * i0)
            total += np.sum(w * (p1 - p0) / 2 * cb**n * ring * sb)
    return normalization(n) * total


def test_normalized_blinn_phong_albedo_never_exceeds_kd_plus_ks(jit_variant):
    """The float64 quadrature: the specular albedo is 1 at normal incidence (C is that normalization) and
    decreases towards grazing incidence, for n from 0 (1 everywhere) to 1e4. Then Monte Carlo of the BSDF itself
    (2^20 samples, 5 sigma) against kd + ks * that albedo."""
    angles = np.radians(np.r_[np.arange(0.0, 90.0, 5.0), 89.0, 89.99])
    for n in (0.0, 0.5, 1.0, 10.0, 100.0, 1e4):
        albedo = np.array([albedo_quadrature(n, theta) for theta in angles])
        assert abs(albedo[0] - 1) < 1e-9, (n, albedo[0])
        assert np.all(albedo <= 1 + 1e-9), (n, albedo.max())
        assert np.all(np.diff(albedo) <= 1e-9), n  # largest at normal incidence
        if n == 0:
            np.testing.assert_allclose(albedo, 1.0, atol=1e-9)
    assert albedo_quadrature(1e4, np.radians(60.0)) < 0.26  # -> cos^2(theta_i) for narrow lobes

    kd, ks, count = 0.3, 0.7, 2**20
    for n in (1.0, 20.0, 1000.0):
        bsdf = blinn(kd=kd, ks=ks, n=n, mode="normalized")
        for k, theta in enumerate(np.radians([0.0, 30.0, 60.0, 85.0])):
            wi = np.array([np.sin(theta), 0.0, np.cos(theta)])
            weights = sample_weights(bsdf, wi, count, seed=k)[:, 0]
            albedo, sigma = weights.mean(), weights.std() / np.sqrt(count)
            expected = kd + ks * albedo_quadrature(n, theta)
            assert abs(albedo - expected) < 5 * sigma + 1e-5, (n, np.degrees(theta), albedo, expected)
            assert albedo < kd + ks + 5 * sigma + 1e-5
            if theta == 0:
                assert abs(albedo - (kd + ks)) < 5 * sigma + 1e-5


def test_normalized_blinn_phong_albedo_for_n_10_is_what_docs_plugins_says():
    """docs/plugins.md's example of the albedo falling towards grazing incidence."""
    albedo = [albedo_quadrature(10.0, theta) for theta in np.radians([30.0, 60.0, 85.0])]
    np.testing.assert_allclose(albedo, [0.805, 0.400, 0.135], atol=5e-4)


def test_blinn_phong_specular_factor_is_bitwise_symmetric(variant):
    """wi + wo = wo + wi, so s(wi, wo) = s(wo, wi) exactly (the normalized BRDF's reciprocity is tested with
    Phong's in test_phong_bsdf.py)."""
    rng = np.random.default_rng(18)
    count = count_for_variant(2000)
    a, b = random_directions(rng, count, upper=True), random_directions(rng, count, upper=True)
    specular = blinn(kd=0.0, ks=1.0, n=30.0)  # classic: eval = ks s
    np.testing.assert_array_equal(call(specular, "eval", a, b), call(specular, "eval", b, a))


def test_model_phong_is_the_default_and_unchanged(variant):
    rng = np.random.default_rng(19)
    count = count_for_variant(1000)
    wi, wo = random_directions(rng, count), random_directions(rng, count)
    for mode in ("classic", "normalized"):
        params = dict(kd=KD, ks=(0.3,) * 3, n=20.0, mode=mode)
        default, explicit, other = phong(**params), phong(model="phong", **params), blinn(**params)
        for method in ("eval", "pdf"):
            np.testing.assert_array_equal(call(default, method, wi, wo), call(explicit, method, wi, wo))
        assert not np.array_equal(call(default, "eval", wi, wo), call(other, "eval", wi, wo))
        assert "model='phong'" in str(default) and "model='blinn-phong'" in str(other)
    values = call(phong(kd=KD, ks=KS, n=20.0), "eval", wi, wo)
    assert_in_model(values, wi, wo, closed_form=classic_closed_form(wi, wo))  # Phong's R.V, as in its own tests
    assert set(mi.traverse(blinn()).keys()) == {"ka", "kd", "ks", "n", "object_id"}  # model is structural


@pytest.mark.parametrize("value", ["blinn", "Blinn-Phong", 1])
def test_unknown_model_is_rejected(variant, value):
    with pytest.raises(ValueError, match=r"phong: parameter 'model' must be one of 'phong', 'blinn-phong', got"):
        harness.plugins.loading.load_dict({"type": "phong", "model": value})


def test_a_registered_model_without_a_kernel_is_refused_in_words(variant):
    from harness import registry

    toy = registry.SpecularModel("toy", "Toy", "the toy's", "spec = 1", code=len(registry.specular_models()))
    registry.register_specular_model(toy)
    try:
        message = "phong: parameter model: this BSDF has no kernel for the specular model 'toy'"
        with pytest.raises(ValueError, match=message):
            harness.plugins.loading.load_dict({"type": "phong", "model": "toy"})
    finally:
        registry.unregister_specular_model("toy")
