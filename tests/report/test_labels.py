"""What the demo's report calls the model's parts: read from the registry, for every registered model."""

from __future__ import annotations

from harness.registry import HIGHER_IS_BETTER, specular_model, specular_models
from harness.report.labels import materials_line, metric_legend


def test_the_report_names_each_materials_specular_model():
    from harness.scene.catalog import resolve_scene

    assert all(specular_model(name).label for name in specular_models())
    assert materials_line(resolve_scene("blinn_sphere")) == "Materials: plastic (Blinn-Phong (N·H)ⁿ, n = 240)."
    assert materials_line(resolve_scene("specular_sphere")) == "Materials: plastic (Phong (R·V)ⁿ, n = 60)."


def test_the_legend_marks_better_the_way_thresholds_judge():
    assert {name for name, info in metric_legend().items() if info["better"] == "higher"} == HIGHER_IS_BETTER
