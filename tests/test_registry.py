"""The model registry: one descriptor per model, read by every place that lists models.

A toy specular model registered here must appear wherever models are listed (the loader, export's rules,
validate's candidates, the report's labels), and each backend without a kernel for it must refuse it in words
rather than shade it as another model; given a kernel (here the oracle's), it is used.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness import registry
from harness.registry import SpecularModel, specular_model, specular_models

TOY = "toy"
SCENE = """
[camera]
origin = [0.0, 0.0, 5.0]
target = [0.0, 0.0, 0.0]
fov = 35.0
width = 32
height = 24
[materials.plastic]
ks = 0.6
n = 60.0
model = "{model}"
[[objects]]
shape = "sphere"
material = "plastic"
radius = 1.0
tessellation = 8
[[lights]]
type = "point"
position = [0.0, 0.0, 5.0]
intensity = 1.0
attenuation = [1.0, 0.0, 0.0]
"""


@pytest.fixture
def toy():
    model = registry.register_specular_model(SpecularModel(
        TOY, "Toy (1)", "the toy's constant 1", "spec = 1 where N.L > 0", code=len(specular_models())))
    try:
        yield model
    finally:
        registry.unregister_specular_model(TOY)


def toy_scene():
    from harness.scene import loads

    return loads(SCENE.format(model=TOY))


def test_the_builtin_models_have_dense_codes_in_order():
    assert specular_models() == ("phong", "blinn-phong")
    assert [specular_model(name).code for name in specular_models()] == [0, 1]
    assert registry.DEFAULT_SPECULAR_MODEL == specular_models()[0]


def test_a_model_is_registered_once_with_the_next_code(toy):
    with pytest.raises(ValueError, match="registered already"):
        registry.register_specular_model(toy)
    with pytest.raises(ValueError, match="code must be 3"):
        registry.register_specular_model(SpecularModel("other", "", "", "", code=7))
    with pytest.raises(ValueError, match="built-in"):
        registry.unregister_specular_model("phong")


def test_the_loader_accepts_a_registered_model_and_lists_it_in_errors(toy):
    from harness.errors import SceneError
    from harness.scene import loads

    assert toy_scene().materials["plastic"].model == TOY
    with pytest.raises(SceneError, match="toy"):
        loads(SCENE.format(model="nonsense"), "toy.toml")


def test_export_writes_every_registered_models_formula(toy):
    from harness.export import shading_rules

    assert shading_rules()["specular"][TOY] == toy.formula
    assert set(shading_rules()["specular"]) == set(specular_models())


def test_the_report_names_a_registered_models_materials_by_its_label(toy):
    from harness.report.labels import materials_line

    assert materials_line(toy_scene()) == "Materials: plastic (Toy (1), n = 60)."


def test_validate_renders_every_other_registered_model_as_a_candidate(toy):
    from harness.scene import loads
    from harness.validate.methods import candidates, pipeline_name

    scene = loads(SCENE.format(model="phong"))
    names = [pipeline_name(c, "phong") for c in candidates(scene)]
    assert "phong, perspective, toy" in names and "flat, toy" in names
    assert "phong, perspective, blinn-phong" in names


def test_backends_without_a_kernel_refuse_the_model_in_words(toy):
    from harness.raster.inputs import shading_inputs
    from harness.shading import error_model

    scene = toy_scene()
    with pytest.raises(ValueError, match="the rasterizer has no kernel for the specular model 'toy'"):
        shading_inputs(scene, np.float32, None)
    with pytest.raises(ValueError, match="the oracle has no kernel for the specular model 'toy'"):
        render_oracle(scene)
    wi = wo = np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="the error model has no kernel for the specular model 'toy'"):
        error_model.local_specular_bounds(wi, wo, 10.0, model=TOY)


def test_the_oracle_uses_a_registered_models_kernel(toy, monkeypatch):
    from harness.shading import oracle

    monkeypatch.setitem(oracle.SPECULAR_FACTORS, TOY, lambda normal, to_light, view, cos_theta, n:
                        np.where(cos_theta > 0, 1.0, 0.0))
    terms = render_oracle(toy_scene())
    lit = terms.diffuse[..., 0] > 0
    # Ip = 1, no attenuation, ks = 0.6: the toy's constant 1 wherever the light reaches.
    np.testing.assert_allclose(terms.specular[lit], 0.6)


def render_oracle(scene):
    from harness.shading import shade

    points = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    material = scene.materials["plastic"]
    return shade(points, points, np.array(scene.camera.origin), material, scene.lights, np.zeros(3))


def test_unknown_model_names_are_refused_with_the_list():
    with pytest.raises(ValueError, match="model: must be one of phong, blinn-phong, got 'toy'"):
        specular_model(TOY)
