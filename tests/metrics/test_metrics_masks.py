"""Masks from AOVs: the silhouette band is a thin ring at object edges, the self-occlusion band a thin line along
an object's own depth steps, and the masks partition as they claim."""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from harness.metrics import masks

SIZE, CENTRE, RADIUS = 64, 31.5, 20.0
ROOT = Path(__file__).resolve().parents[2]
REFERENCE_SET = ROOT / "reference" / "canonical"
#: Relative depth difference of neighbouring pixels (12 pixel footprints at the teapot's distance) and how
#: squarely the deeper one faces the camera, which together only an occlusion edge makes on the teapot.
JUMP, FACING = 0.03, 0.5


@pytest.fixture(scope="module")
def disk_ids():
    """Object 1: a disk of pixel centres closer than RADIUS to the image centre; background 0 elsewhere."""
    rows, cols = np.mgrid[:SIZE, :SIZE]
    distance = np.hypot(rows - CENTRE, cols - CENTRE)
    return np.where(distance < RADIUS, 1.0, 0.0).astype(np.float32), distance


def test_silhouette_band_of_a_disk_is_a_ring_straddling_its_edge(disk_ids):
    ids, distance = disk_ids
    band = masks.silhouette_band(ids)
    # A band pixel has a differently labelled pixel within sqrt(2), so it lies within sqrt(2) of the edge.
    assert np.all(np.abs(distance[band] - RADIUS) <= np.sqrt(2))
    # Every pixel with a differently labelled 4-neighbour is in the band.
    inside = ids > 0
    differs = np.zeros_like(inside)
    differs[1:] |= inside[1:] != inside[:-1]
    differs[:-1] |= inside[1:] != inside[:-1]
    differs[:, 1:] |= inside[:, 1:] != inside[:, :-1]
    differs[:, :-1] |= inside[:, 1:] != inside[:, :-1]
    assert np.all(band[differs])
    # Row 32 (0.5 below the centre) is inside for columns 12..51: the band is the last pixel of each side.
    assert_array_equal(np.nonzero(band[32])[0], [11, 12, 51, 52])


def test_silhouette_band_is_two_pixels_wide_across_a_straight_edge_and_four_with_radius_two():
    ids = np.zeros((9, 10))
    ids[:, 5:] = 3
    assert_array_equal(np.nonzero(masks.silhouette_band(ids)[4])[0], [4, 5])
    assert_array_equal(np.nonzero(masks.silhouette_band(ids, radius=2)[4])[0], [3, 4, 5, 6])


def test_silhouette_band_separates_touching_objects_and_ignores_the_image_border():
    ids = np.ones((6, 6))
    assert not masks.silhouette_band(ids).any()
    ids[:, 3:] = 2
    assert_array_equal(np.nonzero(masks.silhouette_band(ids)[0])[0], [2, 3])


def test_masks_partition_the_image(disk_ids):
    ids, _ = disk_ids
    covered, background = masks.covered(ids), masks.background(ids)
    band, interior = masks.silhouette_band(ids), masks.interior(ids)
    assert not (covered & background).any() and (covered | background).all()
    assert not (interior & band).any()
    assert_array_equal(interior | (band & covered), covered)
    assert covered.sum() + background.sum() == SIZE * SIZE
    assert interior.sum() + (band & covered).sum() == covered.sum()


def test_object_mask_selects_the_requested_ids():
    ids = np.array([[0, 1, 2], [3, 2, 1]], dtype=np.uint32)
    assert_array_equal(masks.object_mask(ids, 2), ids == 2)
    assert_array_equal(masks.object_mask(ids, [1, 3]), (ids == 1) | (ids == 3))


def test_fractional_object_ids_from_a_blending_pixel_filter_are_rejected():
    with pytest.raises(ValueError, match="1 pixels that are not non-negative integers; render it with 1 spp"):
        masks.covered(np.array([[0.0, 0.5], [1.0, 1.0]]))


def test_highlight_marks_pixels_where_specular_luminance_exceeds_diffuse_plus_ambient():
    specular = np.array([[[1.0, 1, 1], [0.2, 0.2, 0.2], [0, 0, 0]]])
    diffuse = np.array([[[0.3, 0.3, 0.3], [0.3, 0.3, 0.3], [0, 0, 0]]])
    ambient = np.full((1, 3, 3), 0.1)
    ambient[0, 2] = 0.0
    # Grey luminance equals the grey value: 1 > 0.4 yes; 0.2 > 0.4 no; 0 > 0 no (background).
    assert_array_equal(masks.highlight(specular, diffuse, ambient), [[True, False, False]])


def test_shadowed_marks_blocked_light_but_not_unlit_or_rounding_differences():
    unoccluded = np.array([[2.0, 2.0, 0.0, 2.0]])
    # One of two equal lights blocked; both blocked; facing away from every light; float32 rounding.
    lit = np.array([[1.0, 0.0, 0.0, 2.0 * (1 - 1e-7)]])
    assert_array_equal(masks.shadowed(lit, unoccluded), [[True, True, False, False]])


def _aovs(diffuse_scale):
    ids = np.zeros((8, 8), np.float32)
    ids[2:6, 1:4], ids[2:6, 4:7] = 1, 2
    channels = {"object_id": ids}
    for name, value in (("ambient", 0.05), ("diffuse", 0.5 * diffuse_scale), ("specular", 0.0)):
        for component in "RGB":
            channels[f"{name}.{component}"] = np.where(ids > 0, value, 0.0).astype(np.float32)
    channels["specular.G"][3, 2] = 5.0
    return channels


def test_standard_masks_builds_every_mask_the_aovs_allow():
    lit, unoccluded = _aovs(0.5), _aovs(1.0)
    built = masks.standard_masks(lit, unoccluded_aovs=unoccluded)
    expected = {"covered", "background", "silhouette_band", "interior", "object_1", "object_2", "highlight"}
    assert set(built) == expected | {"shadowed"}
    assert set(masks.standard_masks(lit)) == expected
    assert set(masks.standard_masks({"object_id": lit["object_id"]})) == expected - {"highlight"}
    assert_array_equal(built["object_1"] | built["object_2"], built["covered"])
    assert_array_equal(np.argwhere(built["highlight"]), [[3, 2]])
    assert_array_equal(built["shadowed"], built["covered"])
    assert all(mask.dtype == np.bool_ and mask.shape == (8, 8) for mask in built.values())


def test_standard_masks_rejects_unoccluded_aovs_without_direct_light():
    with pytest.raises(ValueError, match="unoccluded_aovs needs diffuse and specular"):
        masks.standard_masks(_aovs(1.0), unoccluded_aovs={"object_id": np.zeros((8, 8))})


def _reference(name):
    """object_id, depth and position of a committed reference."""
    from harness.imageio import aov, read_image

    _, aovs = read_image(REFERENCE_SET / f"{name}.exr")
    return aovs["object_id"], aov(aovs, "depth"), aov(aovs, "position")


@pytest.mark.parametrize("name", ["ambient_sphere", "specular_sphere@mesh", "lowpoly_sphere@mesh", "mach_cylinder",
                                  "mach_cylinder@mesh", "spot_floor@mesh", "directional_scene",
                                  "directional_scene@mesh"])
def test_self_occlusion_band_is_empty_on_convex_objects(name):
    # A convex object (or a floor) never hides part of itself: every depth change between its neighbouring
    # pixels is one its own slope allows, even at a sphere's limb and on the coarsest canonical mesh.
    assert not masks.self_occlusion_band(*_reference(name)).any()


def test_self_occlusion_band_covers_the_teapots_own_occlusion_edges():
    from harness.imageio import aov, read_image
    from harness.scene import load_scene

    _, aovs = read_image(REFERENCE_SET / "teapot.exr")
    ids, depth, position = aovs["object_id"], aov(aovs, "depth"), aov(aovs, "position")
    band = masks.self_occlusion_band(ids, depth, position)
    # Independent criterion (the scene's camera and the shading normals, which the band does not read):
    # horizontal or vertical neighbours on the teapot whose depths differ by more than JUMP where the deeper
    # one faces the camera (|N.V| > FACING: a continuous surface there steps by at most 2 footprints, 0.5 %).
    to_hit = position - np.asarray(load_scene(ROOT / "scenes" / "teapot.toml").camera.origin)
    facing = np.abs((aov(aovs, "normal") * to_hit).sum(axis=-1)) / np.linalg.norm(to_hit, axis=-1)
    both_sides = []
    for first, second in (((slice(None), slice(0, -1)), (slice(None), slice(1, None))),
                          ((slice(0, -1), slice(None)), (slice(1, None), slice(None)))):
        near, far = np.minimum(depth[first], depth[second]), np.maximum(depth[first], depth[second])
        deeper_facing = np.where(depth[second] > depth[first], facing[second], facing[first])
        step = (ids[first] > 0) & (ids[second] > 0) & (far - near > JUMP * near) & (deeper_facing > FACING)
        # The handle's edges (where it passes behind the body) lie left of column 40.
        step[:, 40:] = False
        both_sides.append(band[first][step] & band[second][step])
    found = np.concatenate(both_sides)
    assert found.size >= 10 and found.all()
    # A thin line, not a region: a small share of the teapot.
    assert 0 < band.sum() < 0.05 * np.count_nonzero(ids)
    # The spout's occlusion edges (right of column 110), and the lid's right rim, where an OpenGL rasterizer
    # decided coverage otherwise than the reference.
    assert band[:, 110:].sum() >= 10
    assert band[35, 105]


def test_interior_excludes_the_self_occlusion_band():
    ids, depth, position = _reference("teapot")
    band = masks.self_occlusion_band(ids, depth, position)
    inside = masks.interior(ids, depth=depth, position=position)
    assert band.any() and not (inside & band).any()
    assert_array_equal(inside | (band & ~masks.silhouette_band(ids)), masks.interior(ids))
    built = masks.standard_masks({"object_id": ids, "depth": depth, "position.X": position[..., 0],
                                  "position.Y": position[..., 1], "position.Z": position[..., 2]})
    assert_array_equal(built["self_occlusion_band"], band)
    assert_array_equal(built["interior"], inside)


def test_self_occlusion_band_of_a_plane_in_front_of_a_plane_is_the_step_radius_wide_each_side():
    # A pinhole camera at the origin looking down -z; columns 0..4 see a plane at z = -5, columns 5..9 one at
    # z = -8, one object: the step lies between columns 4 and 5 on every row.
    rows, columns = np.mgrid[:9, :10]
    rays = np.stack([(columns - 4.5) / 20, (4 - rows) / 20, -np.ones(rows.shape)], axis=-1)
    plane_z = np.where(columns < 5, -5.0, -8.0)
    position = rays * (plane_z / rays[..., 2])[..., None]
    depth = np.linalg.norm(position, axis=-1)
    ids = np.ones(rows.shape)
    assert_array_equal(np.argwhere(masks.self_occlusion_band(ids, depth, position).any(axis=0)).ravel(), [4, 5])
    assert masks.self_occlusion_band(ids, depth, position)[:, [4, 5]].all()
    assert_array_equal(np.argwhere(masks.self_occlusion_band(ids, depth, position, radius=2).all(axis=0)).ravel(),
                       [3, 4, 5, 6])
    assert masks.self_occlusion_band(ids, depth, position, radius=2).sum() == 4 * 9
    # One plane alone: no step anywhere.
    flat = rays * (-5.0 / rays[..., 2])[..., None]
    assert not masks.self_occlusion_band(ids, np.linalg.norm(flat, axis=-1), flat).any()
