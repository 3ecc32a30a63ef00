"""The diagnoses of ``harness validate`` on images made to order: display-referred output, shadows as a region,
the shading method. No renderer subprocess: the images are our rasterizer's, transformed or re-shaded."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage
from validate_support import ROOT

from harness.metrics import standard_masks
from harness.raster import render
from harness.scene.catalog import resolve_scene, with_size
from harness.validate.display import Display, display_for
from harness.validate.methods import candidates, identify, pipeline_name, scene_model
from harness.validate.pipelines import Frame, Pipeline, render_pipeline
from harness.validate.shadows import shadow_aovs, shadow_findings

SIZE = (48, 36)


def small(name: str):
    return with_size(resolve_scene(name), SIZE)


@pytest.fixture(scope="module")
def sphere():
    scene = small("specular_sphere")
    result = render(scene, shading="phong")
    return scene, result.rgb.astype(np.float64), result.aovs["object_id"] > 0


def test_8bit_clipped_copy_is_detected_as_clipped_at_1_and_8bit_quantised(sphere):
    _, ours, covered = sphere
    assert ours.max() > 1.2  # the highlight exceeds what an 8-bit framebuffer holds
    image = np.round(np.clip(ours, 0.0, 1.0) * 255) / 255
    display = display_for(image.astype(np.float32), ours, covered)
    assert (display.low, display.high, display.bits, display.srgb) == (0.0, 1.0, 8, False)
    clipped = int((ours > 1).any(axis=-1).sum())
    assert display.describe(ours) == (f"display-referred output: clipped at 1 in {clipped} pixels where the reference "
                                      f"reaches {ours.max():.3g}; 8-bit quantised")
    np.testing.assert_array_equal(display.apply(ours), image)


def test_clipped_float_output_is_a_ceiling_without_quantisation(sphere):
    _, ours, covered = sphere
    display = display_for(np.clip(ours, 0.0, 1.0), ours, covered)
    assert (display.low, display.high, display.bits) == (None, 1.0, None)


@pytest.mark.parametrize("bits", [10, 16])
def test_deeper_quantisation_is_found_at_its_own_bit_depth(sphere, bits):
    _, ours, covered = sphere
    levels = 2**bits - 1
    image = np.round(np.clip(ours, 0.0, 1.0) * levels) / levels
    assert display_for(image, ours, covered).bits == bits


def test_scene_referred_float_output_is_left_alone(sphere):
    _, ours, covered = sphere
    display = display_for(ours.astype(np.float32), ours, covered)
    assert display.linear and display.describe(ours) is None


def test_the_brightest_flat_face_is_not_a_ceiling():
    """Flat shading's brightest face is a plateau below the reference's peak; ours has the same plateau."""
    scene = small("specular_sphere")
    flat = render(scene, shading="flat").rgb.astype(np.float64)
    assert display_for(flat, flat, render(scene, shading="flat").aovs["object_id"] > 0).linear


def test_a_flat_face_that_ours_shades_brighter_is_not_a_ceiling():
    """A renderer that shades our brightest flat face a little darker (another point of the face lit, as a provoking
    vertex is) holds its maximum on that face alone, where ours is above it: one repeated value, not a clip (it
    was reported as "clipped at 0.9x in N pixels")."""
    scene = small("specular_sphere")
    result = render(scene, shading="flat")
    flat, covered = result.rgb.astype(np.float64), result.aovs["object_id"] > 0
    levels = flat.max(axis=-1)
    brightest = levels == levels.max()
    factor = (1 + levels[~brightest].max() / levels.max()) / 2  # darker, and still the brightest face
    assert factor < 1 - 1e-3 and int(brightest.sum()) >= 4
    darker = np.where(brightest[..., None], factor * flat, flat)
    assert display_for(darker, flat, covered).linear
    # A real clip of the same flat image, through several faces, is still found.
    ceiling = 0.5 * flat.max()
    assert int((flat.max(axis=-1) > ceiling).sum()) >= 20
    assert display_for(np.minimum(flat, ceiling), flat, covered).high == ceiling


def test_display_transform_is_idempotent(sphere):
    _, ours, _ = sphere
    for display in (Display(0.0, 1.0, 8), Display(0.0, 1.0, 8, srgb=True), Display(None, 0.5)):
        once = display.apply(ours)
        np.testing.assert_array_equal(display.apply(once), once)


def without_shadows(scene):
    return dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, shadows=False)
                                                   for light in scene.lights))


@pytest.fixture(scope="module")
def shadowed():
    """The directional scene: its floor in the sphere's shadow; our Phong render and its geometry AOVs."""
    scene = small("directional_scene")
    result = render(scene, shading="phong")
    aovs = {k: result.aovs[k] for k in ("object_id",)}
    for name in ("position", "normal"):
        for axis, c in enumerate("XYZ"):
            aovs[f"{name}.{c}"] = result.aovs[name][..., axis]
    aovs.update(shadow_aovs(scene, aovs, "mesh"))
    return scene, result.rgb.astype(np.float64), aovs


def test_shadow_aov_marks_the_pixels_whose_light_is_blocked(shadowed):
    scene, ours, aovs = shadowed
    unblocked = render(without_shadows(scene), shading="phong")
    masks = standard_masks(aovs)
    shadow, lit = masks["shadow"], masks["lit"]
    assert shadow.sum() > 20 and not (shadow & lit).any()
    gain = np.abs(unblocked.rgb.astype(np.float64) - ours).max(axis=-1)
    assert (gain[shadow] > 0).all()  # in the shadow the light adds something once unblocked
    assert (gain[lit] == 0).all()  # where the reference is lit, shadow rays changed nothing


def test_an_image_without_shadows_is_named_shadows_missing(shadowed):
    scene, ours, aovs = shadowed
    image = render(without_shadows(scene), shading="phong").rgb
    (finding,) = shadow_findings(image, aovs, scene, "phong", ours)
    assert finding.problem.startswith("shadows missing (light 0, directional)")
    (correct,) = shadow_findings(ours, aovs, scene, "phong", ours)
    assert correct.problem is None and correct.shadowed_in_region == correct.region > 20


def test_an_image_shadowed_where_the_light_reaches_is_named_shadows_where_the_reference_has_none(shadowed):
    """A dark patch far from the real shadow: the light removed there, as an occluder that is not in the scene
    would do."""
    scene, ours, aovs = shadowed
    unlit = render(dataclasses.replace(scene, lights=()), shading="phong").rgb.astype(np.float64)
    masks = standard_masks(aovs)
    far = masks["lit"] & ~ndimage.binary_dilation(masks["shadow"], iterations=6)
    rows, cols = np.nonzero(far)
    patch = np.zeros_like(far)
    patch[rows[:masks["shadow"].sum()], cols[:masks["shadow"].sum()]] = True  # as large as the real shadow
    image = np.where(patch[..., None], unlit, ours)
    (finding,) = shadow_findings(image, aovs, scene, "phong", ours)
    assert finding.problem is not None
    assert finding.problem.startswith("shadows where the reference has none (light 0, directional)"), finding


def test_an_image_with_a_shifted_shadow_is_named_boundary_shifted(shadowed):
    scene, ours, aovs = shadowed
    moved = np.roll(ours, 2, axis=1)  # the shadow (and the floor's shading) two pixels to the right
    (finding,) = shadow_findings(moved, aovs, scene, "phong", ours)
    assert finding.problem is not None and finding.problem.startswith("shadow"), finding


def raster_image(scene, pipeline: Pipeline) -> np.ndarray | None:
    """The rasterizer's image of ``pipeline`` (None for a deviation it does not make): an independent
    renderer of each method, in float32."""
    from harness.raster.render import SceneGeometry
    from harness.scene.geometry import TriangleMesh

    scene = dataclasses.replace(scene, materials={name: dataclasses.replace(mat, model=pipeline.model)
                                                  for name, mat in scene.materials.items()})
    if pipeline.variant == "centroid":
        return render(scene, shading="flat").rgb.astype(np.float64)
    if pipeline.variant == "per pixel":  # Phong shading of the triangles with each vertex given its face's normal
        g = SceneGeometry.from_scene(scene)
        meshes = []
        for index in range(len(scene.objects)):
            faces = g.face_object == index
            corners = g.p_world[g.faces[faces]].reshape(-1, 3)
            meshes.append(TriangleMesh(corners, np.arange(len(corners)).reshape(-1, 3),
                                       np.repeat(g.face_normal[faces], 3, axis=0)))
        return render(scene, shading="phong", meshes=meshes).rgb.astype(np.float64)
    if pipeline.shading in ("gouraud", "phong"):
        return render(scene, shading=pipeline.shading, interp=pipeline.variant).rgb.astype(np.float64)
    return None


#: Our pipelines evaluate the model in float64, the rasterizer in float32: values up to ~2 carry a few float32
#: roundings of relative 2^-24 each (a normalisation, the exponent's log1p, the sums of terms).
FLOAT32_AGREEMENT = 1e-5


@pytest.mark.parametrize("name", ["specular_sphere", "spot_floor", "blinn_sphere", "lowpoly_sphere"])
def test_pipelines_without_conventions_equal_the_rasterizer(name):
    scene = small(name)
    frame = Frame.of(scene)
    for candidate in candidates(scene):
        expected = raster_image(scene, candidate)
        if expected is not None:
            np.testing.assert_allclose(render_pipeline(frame, candidate), expected, atol=FLOAT32_AGREEMENT,
                                       err_msg=pipeline_name(candidate, scene_model(scene)))


@pytest.mark.parametrize("candidate", candidates(small("specular_sphere")),
                         ids=lambda c: pipeline_name(c, "phong"))
def test_each_candidate_methods_own_image_is_identified_as_that_method(candidate):
    scene = small("specular_sphere")
    interior = standard_masks({"object_id": render(scene).aovs["object_id"]})["interior"]
    image = raster_image(scene, candidate)
    if image is None:
        image = render_pipeline(Frame.of(scene), candidate)
    found = identify(image, scene, candidate.shading, interior, floor=FLOAT32_AGREEMENT)
    name = pipeline_name(candidate, "phong")
    assert found.distances[name] <= FLOAT32_AGREEMENT and found.best == name
    deviation = candidate.model != scene_model(scene) or candidate.variant in ("provoking first", "provoking last")
    assert found.contradicts == deviation, found.sentence


def test_gouraud_asked_phong_given_is_named_per_pixel_lighting():
    scene = small("specular_sphere")
    interior = standard_masks({"object_id": render(scene).aovs["object_id"]})["interior"]
    image = raster_image(scene, Pipeline("phong", "perspective", "phong"))
    found = identify(image, scene, "gouraud", interior, floor=FLOAT32_AGREEMENT)
    assert found.contradicts and found.best == "phong, perspective"
    assert found.sentence.endswith("this renderer lights per pixel in its Gouraud mode")


def test_failure_maps_of_a_display_referred_case_show_the_difference_that_was_judged(tmp_path):
    from pathlib import Path

    from harness.imageio import read_exr
    from harness.metrics.error_maps import error_map
    from harness.validate import judge, write_failure_maps
    from harness.validate.references import Reference

    scene = small("specular_sphere")
    result = render(scene, shading="phong")
    ours = result.rgb.astype(np.float64)
    reference = Reference(ours, result.aovs, Path("-"), "mesh")
    image = np.clip(ours, 0.0, 1.0)
    image[:, SIZE[0] // 2:] *= 0.8  # a shading error on the right half; the highlight (upper left) is clipped only
    verdict = judge(image, reference, ours)
    assert not verdict.passed and verdict.transform is not None and verdict.transform.high == 1.0
    files = write_failure_maps(tmp_path, image, reference, ours, verdict.transform)
    assert {"error_abs", "error_abs_raw", "reference_mesh_displayed"} <= set(files)
    judged = read_exr(tmp_path / "test_vs_mesh_abs_error.exr")["Y"]
    raw = read_exr(tmp_path / "test_vs_mesh_raw_abs_error.exr")["Y"]
    # float32 storage of the maps: relative 2^-24 of values below 1
    np.testing.assert_allclose(judged, error_map(np.clip(ours, 0.0, 1.0), image), atol=1e-7)
    np.testing.assert_allclose(raw, error_map(ours, image), rtol=2**-23, atol=1e-7)
    clipped_only = (ours.max(axis=-1) > 1) & (np.arange(SIZE[0]) < SIZE[0] // 2)
    assert clipped_only.any() and np.all(judged[clipped_only] == 0) and np.all(raw[clipped_only] > 0)


def test_failure_maps_of_a_clamped_case_are_against_the_reference_clamped_alike(tmp_path):
    from pathlib import Path

    from harness.imageio import read_exr
    from harness.validate import judge, write_failure_maps
    from harness.validate.references import Reference

    scene = small("specular_sphere")
    result = render(scene, shading="phong")
    ours = result.rgb.astype(np.float64)
    reference = Reference(ours, result.aovs, Path("-"), "mesh")
    image = render_pipeline(Frame.of(scene), Pipeline("phong", "screen", "phong", clamp="diffuse"))
    saturated = (ours - result.aovs["specular"] > 1).any(axis=-1)
    assert saturated.any()  # ambient + diffuse exceeds 1 somewhere: the clamp shows
    verdict = judge(image, reference, ours, scene=scene, shading="phong")
    assert verdict.clamp == "diffuse" and not verdict.passed
    assert "saturates ambient + diffuse to 1 before adding the specular term" in verdict.problem
    write_failure_maps(tmp_path, image, reference, ours, verdict.transform, verdict.clamp)
    judged = read_exr(tmp_path / "test_vs_mesh_abs_error.exr")["Y"]
    raw = read_exr(tmp_path / "test_vs_mesh_raw_abs_error.exr")["Y"]
    assert judged.max() <= FLOAT32_AGREEMENT and (raw[saturated] > 0).all() and raw[saturated].max() > 0.01


def test_coverage_decided_otherwise_at_the_teapots_own_occlusion_edges_does_not_fail():
    """A renderer whose only differences from the reference are its 8-bit framebuffer and which surface covers
    the pixels on the teapot's own depth steps (spout, handle, lid rim: each far-side pixel of a step takes the
    near side's value) passes; judged over the interior without the self-occlusion band, it would not."""
    from harness.metrics.masks import interior, object_ids
    from harness.validate import Display, judge, load_reference
    from harness.validate.diagnose import rms

    scene = resolve_scene("teapot")
    reference = load_reference(scene, "mesh", refs_dir=ROOT / "reference" / "canonical")
    band, depth = reference.masks["self_occlusion_band"], np.asarray(reference.aovs["depth"])
    eight_bit = Display(0.0, 1.0, 8)
    shown = eight_bit.apply(reference.rgb)
    image = shown.copy()
    height, width = band.shape
    flipped = 0
    for y, x in zip(*np.nonzero(band), strict=True):
        nearer = [(depth[y + dy, x + dx], (y + dy, x + dx)) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
                  if 0 <= y + dy < height and 0 <= x + dx < width and band[y + dy, x + dx]
                  and depth[y + dy, x + dx] < 0.9 * depth[y, x]]
        if nearer:
            image[y, x] = shown[min(nearer)[1]]
            flipped += 1
    assert flipped >= 9
    ours = render(scene, shading="phong").rgb.astype(np.float64)
    verdict = judge(image, reference, ours, scene=scene, shading="phong")
    assert verdict.passed, verdict.diagnosis
    (limit,) = [c.limit for c in verdict.checks if c.key == "rmse@interior"]
    without_band = interior(object_ids(reference.aovs["object_id"]))
    assert rms(image - shown, without_band) > limit


def test_an_image_with_negative_values_is_named_so_not_located_in_the_shading(sphere):
    from pathlib import Path

    from harness.validate import judge
    from harness.validate.references import Reference

    scene, ours, _ = sphere
    reference = Reference(ours, render(scene).aovs, Path("-"), "mesh")
    verdict = judge(-ours, reference, ours, scene=scene, shading="phong")
    covered = int((ours > 0).any(axis=-1).sum())
    assert not verdict.passed and verdict.location is None
    assert verdict.problem == (f"{covered} pixels have negative values (down to {-ours.max():.3g}): radiance is "
                               "never negative")
