"""The shadow test: shadow rays are dropped only when no object can block a light from a lit surface point.

Soundness is checked against the oracle's exact float64 visibility on random scenes; the conservative
decisions (smooth meshes, touching objects) are checked to be necessary where the renderers show it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from plan_scenes import directional, floor, point, sphere
from scipy.spatial import Delaunay

from harness.plan import derive_plan, occlusion
from harness.scene import model as m
from harness.shading import light_at
from harness.shading.visibility import scene_visibility

GREY = m.Material("grey", ka=(0.5,) * 3, kd=(0.6,) * 3, ks=(0.3,) * 3, n=20.0)
CAMERA = m.Camera(origin=(0.0, 3.0, 9.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=45.0, width=8,
                  height=6)
TEAPOT_PLACEMENT = m.Transform(translate=(1.0, 0.0, -2.0), rotate=(10.0, -30.0, 5.0), scale=(1.0, 0.8, 1.2))
#: Random scenes in the soundness check, and points sampled on each object of each.
RANDOM_SCENES, POINTS_PER_OBJECT = 200, 400


def test_single_sphere_needs_no_shadow_rays(make_scene):
    plan = derive_plan(make_scene(sphere(), point()))
    assert plan.lights == (0,) and plan.shadow_lights == ()
    assert ("no shadow rays for lights[0] (point): the only object, sphere0, is convex: it can only shadow "
            "itself where N·L <= 0, which the model already zeroes") in plan.reasons


@pytest.mark.parametrize("light", [point(position=(0.5, 6.0, 0.3)),
                                   directional(direction=(-0.3, -1.0, -0.2))])
def test_floor_below_a_sphere_lit_from_above_keeps_shadow_rays(make_scene, light):
    plan = derive_plan(make_scene(floor(), sphere(center=(0.0, 1.5, 0.0)), light))
    assert plan.shadow_lights == (0,)
    assert "shadow rays for lights[0] ({}): sphere1 may lie between rectangle0 and the light".format(
        "point" if "point" in light else "directional") in plan.reasons


def test_two_spheres_lit_from_the_front_need_no_shadow_rays(make_scene):
    scene = make_scene(sphere(center=(-1.5, 0.0, 0.0), radius=0.5),
                       sphere(center=(1.5, 0.0, 0.0), radius=0.5), point(position=(0.0, 0.0, 10.0)))
    assert derive_plan(scene).shadow_lights == ()


def test_sphere_between_the_light_and_the_back_of_a_floor_needs_no_shadow_rays(make_scene):
    # The floor faces down and the light is above it: the floor is never lit, so what the sphere would
    # shadow there is already dark; and the floor is not between the sphere and the light.
    scene = make_scene(floor(normal=(0.0, -1.0, 0.0)), sphere(center=(0.0, 1.5, 0.0), radius=0.5),
                       point(position=(0.0, 4.0, 0.0)))
    assert occlusion(scene, 0) is None


def test_a_sphere_touching_the_floor_keeps_shadow_rays_both_ways(make_scene):
    # Light from below the floor: the floor (not lit) still blocks the sphere's underside.
    scene = make_scene(floor(), sphere(center=(0.0, 1.0, 0.0)), point(position=(0.0, -3.0, 0.0)))
    assert occlusion(scene, 0) == "rectangle0 may lie between sphere1 and the light"


@pytest.mark.parametrize(("backend", "geometry"), [("raster", "mesh"), ("mitsuba", "mesh")])
def test_smooth_mesh_sphere_keeps_shadow_rays_and_a_faceted_one_drops_them(make_scene, backend, geometry):
    smooth = derive_plan(make_scene(sphere(tessellation=8), point()), backend, geometry=geometry)
    faceted = derive_plan(make_scene(sphere(tessellation=8, smooth=False), point()), backend,
                          geometry=geometry)
    assert smooth.shadow_lights == (0,) and any(r.endswith("(the shadow terminator)") for r in smooth.reasons)
    assert faceted.shadow_lights == ()


def test_teapot_keeps_shadow_rays(scenes_dir):
    text = (scenes_dir / "teapot.toml").read_text() + "shadows = true\n"  # the file ends in its light table
    from harness.scene import loads

    plan = derive_plan(loads(text))
    assert plan.shadow_lights == (0,)
    assert ("shadow rays for lights[0] (point): teapot0 is not known to be convex: it can shadow itself"
            in plan.reasons)


def test_light_that_asks_for_no_shadows_traces_none(make_scene):
    plan = derive_plan(make_scene(floor(), sphere(center=(0.0, 1.5, 0.0)), point(shadows=False)))
    assert plan.shadow_lights == () and not any("shadow" in r for r in plan.reasons)


# -- soundness against exact visibility ----------------------------------------------------------------------

def _unit(v) -> np.ndarray:
    return np.asarray(v) / np.linalg.norm(v)


def random_scene(rng) -> m.Scene:
    objects = []
    for index in range(int(rng.integers(1, 4))):
        kind = rng.choice(["sphere", "rectangle", "cylinder"])
        common = {"name": f"{kind}{index}", "material": "grey", "smooth": True, "index": index}
        center = tuple(rng.uniform(-3, 3, 3))
        if kind == "sphere":
            objects.append(m.Sphere(**common, center=center, radius=float(rng.uniform(0.3, 1.0))))
        elif kind == "rectangle":
            objects.append(m.Rectangle(**common, center=center, normal=tuple(_unit(rng.normal(size=3))),
                                       size=tuple(rng.uniform(0.5, 3.0, 2))))
        else:
            p1 = np.asarray(center) + _unit(rng.normal(size=3)) * rng.uniform(0.5, 2.0)
            objects.append(m.Cylinder(**common, p0=center, p1=tuple(p1), radius=float(rng.uniform(0.2, 0.6))))
    if rng.random() < 0.5:
        light = m.PointLight(intensity=(1.0,) * 3, shadows=True, position=tuple(rng.uniform(-6, 6, 3)))
    else:
        light = m.DirectionalLight(intensity=(1.0,) * 3, shadows=True,
                                   direction=tuple(_unit(rng.normal(size=3))))
    return m.Scene(name="random", file=Path("<random>"), camera=CAMERA, ambient=(0.1,) * 3,
                   materials={"grey": GREY}, objects=tuple(objects), lights=(light,))


def surface_points(obj: m.Object, rng, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniformly spread points on the exact surface and their outward (shading) normals."""
    if isinstance(obj, m.Sphere):
        normals = rng.normal(size=(count, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return np.asarray(obj.center) + obj.radius * normals, normals
    if isinstance(obj, m.Rectangle):
        u, v, n = obj.frame()
        a, b = rng.uniform(-0.5, 0.5, (2, count))
        p = np.asarray(obj.center) + (a * obj.size[0])[:, None] * u + (b * obj.size[1])[:, None] * v
        return p, np.broadcast_to(n, p.shape)
    p0, p1 = np.asarray(obj.p0), np.asarray(obj.p1)
    w = _unit(p1 - p0)
    u = _unit(np.cross(w, m._default_tangent(w)))
    v = np.cross(w, u)
    phi, h = rng.uniform(0, 2 * np.pi, count), rng.uniform(0, 1, count)
    normals = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    return p0 + h[:, None] * (p1 - p0) + obj.radius * normals, normals


def test_dropped_shadow_rays_never_had_an_occluder_on_random_scenes():
    rng = np.random.default_rng(7)
    dropped = blocked_scenes = 0
    for _ in range(RANDOM_SCENES):
        scene = random_scene(rng)
        light = scene.lights[0]
        claim_unblocked = occlusion(scene, 0) is None
        visible = scene_visibility(scene)
        any_blocked = False
        for obj in scene.objects:
            p, n = surface_points(obj, rng, POINTS_PER_OBJECT)
            to_light, _, dist = light_at(light, p)
            lit = np.einsum("ij,ij->i", n, to_light) > 0
            blocked = lit & ~visible(light, p, to_light, dist)
            any_blocked |= bool(blocked.any())
            if claim_unblocked:
                assert not blocked.any(), f"{obj.name}: {blocked.sum()} lit points are shadowed in {scene}"
        dropped += claim_unblocked
        blocked_scenes += any_blocked
    # Both outcomes occur often enough for the check to mean something.
    assert dropped > 0.2 * RANDOM_SCENES and blocked_scenes > 0.1 * RANDOM_SCENES, (dropped, blocked_scenes)


# -- the geometric facts the test relies on ------------------------------------------------------------------

@pytest.mark.parametrize("tessellation", [3, 8, 24])
@pytest.mark.parametrize("obj", [
    m.Sphere("s", "grey", True, 0, center=(0.5, -1.0, 2.0), radius=1.3),
    m.Cylinder("c", "grey", True, 0, p0=(0.0, -1.0, 0.5), p1=(1.0, 2.0, -0.5), radius=0.7),
    m.Teapot("t", "grey", True, 0, transform=TEAPOT_PLACEMENT),
], ids=["sphere", "cylinder", "teapot"])
def test_hull_points_contain_every_tessellation(obj, tessellation):
    if isinstance(obj, m.Teapot):
        tessellation = max(tessellation, 2)
    hull = Delaunay(obj.hull_points())
    vertices = obj.triangulate(tessellation).p_world
    assert (hull.find_simplex(vertices, tol=1e-9) >= 0).all()


def test_hull_points_of_a_rectangle_are_its_four_corners():
    rect = m.Rectangle("r", "grey", True, 0, center=(1.0, 2.0, 3.0), normal=(0.0, 0.6, 0.8), size=(2.0, 4.0),
                       tessellation=5)
    u, v, n = rect.frame()
    local = (rect.hull_points() - rect.center) @ np.stack([u, v, n]).T
    expected = [[su * 1.0, sv * 2.0, 0.0] for su in (-1, 1) for sv in (-1, 1)]
    np.testing.assert_allclose(local[np.lexsort(local[:, ::-1].T)], expected, atol=1e-12)


@pytest.mark.parametrize("obj", [
    m.Sphere("s", "grey", False, 0, center=(0.0, 1.0, 0.0), radius=1.0, tessellation=8),
    m.Sphere("s", "grey", False, 0, center=(0.0, 1.0, 0.0), radius=1.0, tessellation=33),
    m.Cylinder("c", "grey", False, 0, p0=(0.0, -1.0, 0.0), p1=(0.3, 1.0, 0.2), radius=0.5, tessellation=7),
], ids=["sphere8", "sphere33", "cylinder7"])
def test_faceted_sphere_and_cylinder_meshes_are_convex_with_outward_normals(obj):
    # Every vertex lies on or behind the plane of every face, whose (flat) normal then supports the solid.
    mesh = obj.triangulate()
    face_points = mesh.p_world[mesh.faces[:, 0]]
    face_normals = mesh.n_world[mesh.faces[:, 0]]
    heights = np.einsum("fvk,fk->fv", mesh.p_world[None] - face_points[:, None], face_normals)
    assert heights.max() < 1e-12
    assert heights.min() < -0.1  # normals point out of the solid, not into it
