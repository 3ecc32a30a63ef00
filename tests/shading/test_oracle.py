"""The float64 oracle of the seed's model against closed forms, term by term."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.scene import DirectionalLight, Material, PointLight, SpotLight
from harness.shading import light_at, shade, specular_power

ORIGIN = np.zeros((1, 3))
UP = np.array([[0.0, 0.0, 1.0]])
MAT = Material("m", ka=(0.2, 0.3, 0.4), kd=(0.5, 0.5, 0.5), ks=(0.25, 0.25, 0.25), n=8.0)


def _sun(direction, intensity=1.0, shadows=False):
    return DirectionalLight(intensity=(intensity,) * 3, shadows=shadows, direction=tuple(direction))


def test_ambient_only_is_ka_times_ia_everywhere():
    t = shade(np.random.default_rng(0).normal(size=(10, 3)), np.tile(UP, (10, 1)), np.array([0, 0, 5.0]), MAT, (),
              np.array([1.0, 2.0, 0.5]))
    np.testing.assert_allclose(t.total, np.tile([0.2, 0.6, 0.2], (10, 1)))


def test_diffuse_is_ip_kd_cos_theta():
    theta = math.radians(60)
    light = _sun([-math.sin(theta), 0, -math.cos(theta)], intensity=2.0)
    t = shade(ORIGIN, UP, np.array([0, 0, 5.0]), Material("d", kd=(0.5,) * 3), (light,), np.zeros(3))
    np.testing.assert_allclose(t.diffuse, [[0.5, 0.5, 0.5]], rtol=1e-14)  # 2 · 0.5 · cos 60°
    np.testing.assert_allclose(t.specular, 0)


def test_light_behind_the_surface_contributes_nothing():
    t = shade(ORIGIN, UP, np.array([0, 0, 5.0]), MAT, (_sun([0, 0.1, 1.0]),), np.zeros(3))
    np.testing.assert_allclose(t.diffuse + t.specular, 0)


def test_specular_peak_is_ks_ip_at_the_mirror_direction():
    # Light and viewer both along the normal: R = V, cos α = 1.
    t = shade(ORIGIN, UP, np.array([0, 0, 3.0]), MAT, (_sun([0, 0, -1.0]),), np.zeros(3))
    np.testing.assert_allclose(t.specular, [[0.25] * 3], rtol=1e-14)


def test_specular_falls_off_as_cos_alpha_to_the_n():
    # Light along the normal, viewer at angle α from it: R = N, cos α = N·V.
    alpha = math.radians(20)
    eye = np.array([math.sin(alpha), 0, math.cos(alpha)]) * 4
    t = shade(ORIGIN, UP, eye, MAT, (_sun([0, 0, -1.0]),), np.zeros(3))
    np.testing.assert_allclose(t.specular[0, 0], 0.25 * math.cos(alpha) ** 8, rtol=1e-13)


def _in_plane(angle_deg: float, distance: float = 1.0) -> np.ndarray:
    """The point at ``angle_deg`` from the normal +z in the xz-plane (positive angles towards +x)."""
    a = math.radians(angle_deg)
    return np.array([math.sin(a), 0.0, math.cos(a)]) * distance


def test_specular_peak_sits_at_the_mirror_direction_of_a_light_off_the_normal():
    """L at 30° on one side: R = 2(N·L)N − L lies at 30° on the *other* side, so the viewer there sees ks·Ip
    and a viewer along L itself (where an oracle that skipped the reflection would put the peak) sees
    cos(60°)ⁿ of it."""
    light = _sun(-_in_plane(30.0), intensity=2.0)
    mirror = shade(ORIGIN, UP, _in_plane(-30.0, 4.0), MAT, (light,), np.zeros(3))
    along_light = shade(ORIGIN, UP, _in_plane(30.0, 4.0), MAT, (light,), np.zeros(3))
    np.testing.assert_allclose(mirror.specular, [[2 * 0.25] * 3], rtol=1e-14)
    np.testing.assert_allclose(along_light.specular, [[2 * 0.25 * math.cos(math.radians(60)) ** 8] * 3], rtol=1e-13)
    np.testing.assert_allclose(mirror.diffuse, [[2 * 0.5 * math.cos(math.radians(30))] * 3], rtol=1e-14)


@pytest.mark.parametrize("view_deg", [-50.0, -30.0, -10.0, 0.0, 45.0, 80.0])
def test_specular_off_the_normal_is_cos_of_the_angle_to_the_mirror_direction_to_the_n(view_deg):
    """L at 30°, the viewer anywhere in the plane: α = |view − (−30°)|, cosⁿα where α < 90°, else 0."""
    light = _sun(-_in_plane(30.0))
    t = shade(ORIGIN, UP, _in_plane(view_deg, 3.0), MAT, (light,), np.zeros(3))
    alpha = math.radians(abs(view_deg + 30.0))
    expected = 0.25 * math.cos(alpha) ** 8 if alpha < math.pi / 2 else 0.0
    np.testing.assert_allclose(t.specular[0], [expected] * 3, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(t.diffuse[0], [0.5 * math.cos(math.radians(30))] * 3, rtol=1e-14)


def test_point_light_off_the_normal_combines_attenuation_cos_theta_and_the_mirror_direction():
    """A point light at 30° and distance 2 with 1/(1 + d²) attenuation, the viewer at the mirror direction."""
    light = PointLight(intensity=(5.0,) * 3, shadows=False, position=tuple(_in_plane(30.0, 2.0)),
                       attenuation=(1.0, 0.0, 1.0))
    t = shade(ORIGIN, UP, _in_plane(-30.0, 3.0), MAT, (light,), np.zeros(3))
    arriving = 5.0 / (1.0 + 4.0)
    np.testing.assert_allclose(t.diffuse, [[arriving * 0.5 * math.cos(math.radians(30))] * 3], rtol=1e-14)
    np.testing.assert_allclose(t.specular, [[arriving * 0.25] * 3], rtol=1e-14)


def test_specular_is_zero_beyond_ninety_degrees_from_the_mirror_direction():
    r = np.array([[0, 0, 1.0]])
    v = np.array([[1.0, 0, -0.01]]) / np.linalg.norm([1.0, 0, -0.01])
    assert specular_power(r, v, 0.0)[0] == 0.0 and specular_power(r, v, 3.0)[0] == 0.0


def test_stable_specular_power_matches_exact_value_at_huge_exponents():
    # cos(1e-3)^1e6 = exp(1e6 · log cos 1e-3) = 0.6065...; the naive float32 pow gives 0.621.
    alpha, n = 1e-3, 1e6
    r = np.array([[0, 0, 1.0]])
    v = np.array([[math.sin(alpha), 0, math.cos(alpha)]])
    exact = math.exp(n * math.log(math.cos(alpha)))
    assert math.isclose(specular_power(r, v, n)[0], exact, rel_tol=1e-9)


def test_point_light_attenuation_is_one_over_the_quadratic():
    light = PointLight(intensity=(10.0,) * 3, shadows=False, position=(0, 0, 2.0), attenuation=(1.0, 0.5, 0.25))
    _, intensity, dist = light_at(light, ORIGIN)
    assert dist[0] == 2.0
    np.testing.assert_allclose(intensity, [[10 / (1 + 1 + 1)] * 3], rtol=1e-15)


def test_spot_is_zero_outside_cutoff_and_cos_psi_to_the_e_inside():
    spot = SpotLight(intensity=(1.0,) * 3, shadows=False, position=(0, 0, 1.0), attenuation=(1.0, 0, 0),
                     direction=(0, 0, -1.0), cutoff=30.0, exponent=3.0)
    angles = np.radians([0.0, 20.0, 29.9, 30.1, 60.0])
    points = np.stack([np.tan(angles), np.zeros_like(angles), np.zeros_like(angles)], 1)
    _, intensity, _ = light_at(spot, points)
    expected = np.where(angles <= math.radians(30), np.cos(angles) ** 3, 0.0)
    np.testing.assert_allclose(intensity[:, 0], expected, rtol=1e-12)


def test_spot_exponent_zero_is_a_hard_edged_cone():
    spot = SpotLight(intensity=(2.0,) * 3, shadows=False, position=(0, 0, 1.0), attenuation=(1.0, 0, 0),
                     direction=(0, 0, -1.0), cutoff=45.0, exponent=0.0)
    _, intensity, _ = light_at(spot, np.array([[0.0, 0, 0], [0.99, 0, 0], [1.01, 0, 0]]))
    np.testing.assert_allclose(intensity[:, 0], [2.0, 2.0, 0.0])


def test_shadowed_light_keeps_only_the_ambient_term():
    light = _sun([0, 0, -1.0], shadows=True)
    blocked = shade(ORIGIN, UP, np.array([0, 0, 3.0]), MAT, (light,), np.ones(3),
                    visibility=lambda *a: np.array([False]))
    np.testing.assert_allclose(blocked.total, [MAT.ka])


@pytest.mark.parametrize("scale", [1e-30, 1.0, 1e30])
def test_terms_scale_linearly_with_light_intensity(scale):
    base = shade(ORIGIN, UP, np.array([1, 0, 3.0]), MAT, (_sun([0.3, 0, -1.0]),), np.zeros(3))
    scaled = shade(ORIGIN, UP, np.array([1, 0, 3.0]), MAT, (_sun([0.3, 0, -1.0], intensity=scale),), np.zeros(3))
    np.testing.assert_allclose(scaled.total, base.total * scale, rtol=1e-13)


# ---------------------------------------------------------------------------------------------------------
# Blinn-Phong: (N·H)ⁿ with the half vector H = unit(L + V)

BLINN = Material("b", ka=(0.2, 0.3, 0.4), kd=(0.5, 0.5, 0.5), ks=(0.25, 0.25, 0.25), n=8.0, model="blinn-phong")


@pytest.mark.parametrize(("light_deg", "view_deg"), [(30.0, -30.0), (50.0, 10.0), (70.0, -10.0), (20.0, 80.0)])
def test_blinn_phong_specular_is_cos_to_the_n_of_the_half_vectors_angle_to_the_normal(light_deg, view_deg):
    """L and V in the xz-plane at angles a and b from N: H bisects them, at (a + b)/2, so cosβ = cos((a + b)/2).
    Neither L nor V lies along N, and the Phong term of the same geometry (cos(a + b)ⁿ) differs."""
    light = _sun(-_in_plane(light_deg), intensity=2.0)
    t = shade(ORIGIN, UP, _in_plane(view_deg, 4.0), BLINN, (light,), np.zeros(3))
    beta = math.radians((light_deg + view_deg) / 2.0)
    np.testing.assert_allclose(t.specular[0], [2 * 0.25 * math.cos(beta) ** 8] * 3, rtol=1e-13)
    np.testing.assert_allclose(t.diffuse[0], [2 * 0.5 * math.cos(math.radians(light_deg))] * 3, rtol=1e-14)
    phong = shade(ORIGIN, UP, _in_plane(view_deg, 4.0), MAT, (light,), np.zeros(3))
    if light_deg + view_deg != 0:  # V at the mirror direction: α = β = 0 in both models
        assert not np.allclose(phong.specular, t.specular, rtol=1e-3)


def test_blinn_phong_with_the_light_at_the_viewer_is_cos_theta_to_the_n_where_phong_is_cos_two_theta():
    """L = V at θ from N: H = L, so cosβ = cosθ, while R·V = cos 2θ."""
    theta = math.radians(25.0)
    light = _sun(-_in_plane(25.0))
    blinn = shade(ORIGIN, UP, _in_plane(25.0, 3.0), BLINN, (light,), np.zeros(3))
    phong = shade(ORIGIN, UP, _in_plane(25.0, 3.0), MAT, (light,), np.zeros(3))
    np.testing.assert_allclose(blinn.specular[0, 0], 0.25 * math.cos(theta) ** 8, rtol=1e-13)
    np.testing.assert_allclose(phong.specular[0, 0], 0.25 * math.cos(2 * theta) ** 8, rtol=1e-13)


def test_blinn_phong_is_zero_where_the_light_is_opposite_the_viewer():
    """L = −V: L + V = 0 has no direction, so there is no half vector and no highlight (not NaN). (Exactly
    opposite: near it, H's direction is decided by rounding, which the error model marks as a threshold.)"""
    light = _sun([0.0, 0.0, -1.0])
    t = shade(ORIGIN, UP, np.array([0.0, 0.0, -3.0]), BLINN, (light,), np.zeros(3))
    assert np.isfinite(t.total).all()
    assert (t.specular == 0).all()


def test_blinn_phong_is_zero_where_the_half_vector_is_below_the_surface():
    """N·H <= 0 (here L just above the horizon and V far below it) gives 0 for every n, 0 included."""
    light = _sun(-_in_plane(85.0))
    for n in (0.0, 3.0):
        mat = Material("b", ks=(1.0,) * 3, kd=(0.0,) * 3, n=n, model="blinn-phong")
        t = shade(ORIGIN, UP, _in_plane(-170.0, 3.0), mat, (light,), np.zeros(3))
        assert (t.specular == 0).all()


def test_blinn_phong_exponent_zero_gives_ks_wherever_the_half_vector_is_above_the_surface():
    mat = Material("b", ks=(0.5,) * 3, kd=(0.0,) * 3, n=0.0, model="blinn-phong")
    t = shade(ORIGIN, UP, _in_plane(-60.0, 3.0), mat, (_sun(-_in_plane(10.0)),), np.zeros(3))
    np.testing.assert_array_equal(t.specular, [[0.5] * 3])


def test_blinn_phong_stays_accurate_at_huge_exponents():
    """cosⁿβ from |N − H|²/2: the exact exp(n·log cos β) at n = 1e8, β = 1e-4 (cosβ rounds to 1 − 5e-9 in
    float64, which the naive pow would raise to 0.6 instead of exp(−0.5))."""
    beta, n = 1e-4, 1e8
    light = _sun([-math.sin(beta), 0.0, -math.cos(beta)])  # L at β, V along N: H at β/2
    mat = Material("b", ks=(1.0,) * 3, kd=(0.0,) * 3, n=n, model="blinn-phong")
    t = shade(ORIGIN, UP, np.array([0, 0, 3.0]), mat, (light,), np.zeros(3))
    exact = math.exp(n * math.log(math.cos(beta / 2)))
    assert math.isclose(t.specular[0, 0], exact, rel_tol=1e-7)
