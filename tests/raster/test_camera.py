"""The rasterizer's camera is Mitsuba's ``perspective`` sensor: closed forms, then Mitsuba itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.raster import clip, projection, ray_directions, render, sample_offsets
from harness.raster.render import SceneGeometry
from harness.scene import Camera

CAMERAS = {
    "centred": dict(origin=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0, width=48,
                    height=32),
    "off_centre": dict(origin=(1.5, 2.0, 6.0), target=(0.7, 0.3, -0.5), up=(0.0, 1.0, 0.0), fov=40.0, width=48,
                       height=32),
    "tilted_up": dict(origin=(0.5, 1.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.4, 1.0, 0.2), fov=40.0, width=48,
                      height=32),
    "landscape": dict(origin=(0.5, 1.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=45.0, width=64,
                      height=40),
    "portrait": dict(origin=(0.5, 1.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=45.0, width=40,
                     height=64),
    "wide": dict(origin=(0.5, 1.0, 4.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=100.0, width=48,
                 height=32),
    "narrow": dict(origin=(0.5, 1.0, 5.0), target=(0.1, 0.2, 0.0), up=(0.0, 1.0, 0.0), fov=12.0, width=48,
                   height=32),
}


def _camera(name: str, **changes) -> Camera:
    return Camera(**{**CAMERAS[name], **changes})


@pytest.mark.parametrize("name", CAMERAS)
def test_pixel_centre_rays_project_to_pixel_centres(name):
    camera = _camera(name)
    proj = projection(camera)
    rays = ray_directions(camera)
    points = proj.origin + 3.7 * rays  # any distance along the ray
    screen = proj.world_to_screen(points)
    j, i = np.meshgrid(np.arange(camera.height) + 0.5, np.arange(camera.width) + 0.5, indexing="ij")
    # float64 round trip through a 4x4 matrix and a division: ~1e-13 px
    np.testing.assert_allclose(screen[..., 0], i, atol=1e-9)
    np.testing.assert_allclose(screen[..., 1], j, atol=1e-9)


def test_camera_x_axis_points_to_the_image_left_and_y_up():
    camera = _camera("off_centre")
    proj = projection(camera)
    left, up, forward = (camera.to_world()[:3, k] for k in range(3))
    centre = proj.origin + 4.0 * forward
    x_left, _ = proj.world_to_screen(centre + 0.3 * left)
    _, y_up = proj.world_to_screen(centre + 0.3 * up)
    assert x_left < camera.width / 2 and y_up < camera.height / 2


@pytest.mark.parametrize("name", ["landscape", "portrait", "wide", "narrow"])
def test_fov_spans_the_image_width(name):
    camera = _camera(name)
    proj = projection(camera)
    left, _, forward = (camera.to_world()[:3, k] for k in range(3))
    half = math.radians(camera.fov / 2)
    for side, expected in ((1.0, 0.0), (-1.0, camera.width)):  # +x camera is the image's left
        direction = math.cos(half) * forward + side * math.sin(half) * left
        x, y = proj.world_to_screen(proj.origin + 2.0 * direction)
        np.testing.assert_allclose([x, y], [expected, camera.height / 2], atol=1e-9)


def test_clip_depth_is_zero_at_the_near_plane_and_one_at_the_far_plane():
    camera = _camera("off_centre", near=0.5, far=50.0)
    proj = projection(camera)
    for depth, expected in ((0.5, 0.0), (50.0, 1.0)):
        p_clip = proj.world_to_clip @ np.append(proj.origin + depth * proj.forward, 1.0)
        np.testing.assert_allclose(p_clip[3], depth, rtol=1e-14)
        np.testing.assert_allclose(p_clip[2] / p_clip[3], expected, atol=1e-12)


def test_samples_are_the_pixel_centre_for_k1_and_an_ordered_grid_for_k3():
    np.testing.assert_array_equal(sample_offsets(1), [[0.5, 0.5]])
    grid = sample_offsets(3)
    np.testing.assert_allclose(grid[:3], [[1 / 6, 1 / 6], [0.5, 1 / 6], [5 / 6, 1 / 6]])
    np.testing.assert_allclose(np.sort(np.unique(grid[:, 1])), [1 / 6, 0.5, 5 / 6])


# ---------------------------------------------------------------------------------------------------------
# Against Mitsuba's own sensor and ray tracer

OBJECTS = """
[[objects]]
shape = "sphere"
material = "m"
center = [0.0, 0.3, 0.0]
radius = 0.8
tessellation = 20
[[objects]]
shape = "rectangle"
material = "m"
center = [0.0, -1.0, 0.0]
size = [6.0, 6.0]
tessellation = 3
[[objects]]
shape = "cylinder"
material = "m"
p0 = [1.6, -0.9, -0.5]
p1 = [1.4, 0.9, -0.8]
radius = 0.3
tessellation = 10
"""

#: A pixel centre closer than this to a projected triangle edge may be covered by either side: float32
#: ray tracing (Mitsuba) against float64 edge functions (ours).
EDGE_PX = 1e-5
#: Mitsuba intersects in float32: measured max |Δposition| 3.9e-6 over these cameras (scene size ~5,
#: a few float32 ulps); 2e-5 leaves 5x headroom.
POSITION_ATOL = 2e-5


def mitsuba_aovs(mi, scene) -> tuple[np.ndarray, np.ndarray]:
    """World position (H, W, 3) and object id (H, W) (index + 1, 0 background) from Mitsuba's ``aov``
    integrator, every object a ``mi.Mesh`` of our triangulation, one ray through each pixel centre."""
    import drjit as dr

    from harness.mitsuba.scene import mesh_object, sensor_dict

    desc = {"type": "scene", "integrator": {"type": "aov", "aovs": "pos:position,sid:shape_index"},
            "sensor": sensor_dict(scene.camera)}
    for obj in scene.objects:
        desc[f"object_{obj.index}"] = mesh_object(f"object_{obj.index}", obj.triangulate(), {"type": "diffuse"})
    mi_scene = mi.load_dict(desc)
    image = np.array(mi.render(mi_scene))
    # In JIT variants the shape index AOV is the shape's registry id; map it to our object ids.
    registry = np.array(dr.reinterpret_array(mi.UInt32, mi_scene.shapes_dr()))
    index = {int(reg): int(shape.id().split("_")[1]) + 1 for reg, shape in zip(registry, mi_scene.shapes(),
                                                                                strict=True)}
    object_id = np.vectorize(lambda v: index.get(int(v), 0))(np.rint(image[..., 3]))
    return image[..., :3], object_id


def edge_distance(scene) -> np.ndarray:
    """Distance (H, W) in pixels from each pixel centre to the nearest edge of any projected triangle."""
    camera = scene.camera
    geometry = SceneGeometry.from_scene(scene)
    p_clip = clip.transform_vertices(geometry.p_world, projection(camera).world_to_clip)
    tri = clip.clip_triangles(p_clip, geometry.faces, camera.width, camera.height).p_screen
    a = tri.reshape(-1, 2)
    b = np.roll(tri, -1, axis=1).reshape(-1, 2)
    j, i = np.meshgrid(np.arange(camera.height) + 0.5, np.arange(camera.width) + 0.5, indexing="ij")
    centres = np.stack([i.ravel(), j.ravel()], axis=1)
    best = np.full(len(centres), np.inf)
    for start in range(0, len(a), 512):
        ea, eb = a[start:start + 512], b[start:start + 512]
        d = eb - ea
        t = np.einsum("pek,ek->pe", centres[:, None] - ea[None], d) / np.maximum(np.einsum("ek,ek->e", d, d), 1e-300)
        closest = ea[None] + np.clip(t, 0, 1)[..., None] * d[None]
        best = np.minimum(best, np.linalg.norm(centres[:, None] - closest, axis=-1).min(axis=1))
    return best.reshape(camera.height, camera.width)


@pytest.mark.parametrize("name", [*CAMERAS, "near_plane_cuts_the_sphere"])
def test_coverage_and_positions_equal_mitsuba(mitsuba, make_scene, name):
    if name == "near_plane_cuts_the_sphere":
        params = dict(CAMERAS["centred"], near=4.5)  # the sphere's front reaches z_camera = 4.2
    else:
        params = CAMERAS[name]
    scene = make_scene(OBJECTS, **{k: v for k, v in params.items()})
    mi_position, mi_object = mitsuba_aovs(mitsuba, scene)
    ours = render(scene, shading="flat")
    our_object = ours.aovs["object_id"].astype(int)
    ambiguous = edge_distance(scene) < EDGE_PX
    assert (mi_object > 0).sum() > 0.1 * mi_object.size  # the objects are in view
    differ = (our_object != mi_object) & ~ambiguous
    assert not differ.any(), f"{differ.sum()} pixels differ, e.g. {np.argwhere(differ)[:5].tolist()}"
    both = (our_object > 0) & (our_object == mi_object) & ~ambiguous
    np.testing.assert_allclose(ours.aovs["position"][both], mi_position[both], rtol=0, atol=POSITION_ATOL)
