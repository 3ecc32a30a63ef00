"""The errors the README quotes from the full sweep (``docs/make_figures.sh``) are what those configs measure.

Only the accuracy side is re-measured here (times are machine noise; the README says where they come from):
each named config is rendered once and compared with the sweep's own references, exactly as the sweep does.
"""

from __future__ import annotations

import functools

import pytest
from readme_support import assert_near, stated

from harness.scene import load_scene
from harness.sweep.config import Config, preset
from harness.sweep.run import References, measure_config

pytestmark = pytest.mark.slow
SCENES = {"specular sphere": "specular_sphere", "teapot": "teapot"}


@functools.cache
def references(name: str) -> References:
    scene = load_scene(f"scenes/{SCENES[name]}.toml")
    return References(scene, preset("full").path_reference_spp)


def error(name: str, config: Config, metric: str) -> float:
    scene = load_scene(f"scenes/{SCENES[name]}.toml")
    return measure_config(scene, config, references(name), repeats=1)["errors"]["all"][metric]


def test_the_readmes_speed_accuracy_sentences_name_what_those_configs_measure(monkeypatch):
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    phong, gouraud = stated(r"Phong at tessellation 96, perspective interpolation \(rmse ([\d.]+)\) matches Gouraud at "
                            r"tessellation 256, perspective interpolation \(Gouraud's best, ([\d.]+)\)")
    assert_near(float(phong), error("specular sphere", Config(tessellation=96, interp="perspective"), "rmse"))
    assert_near(float(gouraud), error("specular sphere", Config(shading="gouraud", tessellation=256,
                                                                  interp="perspective"), "rmse"))
    phong, gouraud = stated(r"Phong at tessellation 24, perspective interpolation \(rmse ([\d.]+)\) matches Gouraud at "
                            r"tessellation 32 \(Gouraud's best, ([\d.]+)\)")
    assert_near(float(phong), error("teapot", Config(tessellation=24, interp="perspective"), "rmse"))
    assert_near(float(gouraud), error("teapot", Config(shading="gouraud", tessellation=32), "rmse"))


BUDGET_ROWS = [
    ("flip ≤ 0.05", "specular sphere", "analytic truth", "Gouraud at tessellation 32, perspective", "flip",
     Config(shading="gouraud", tessellation=32, interp="perspective")),
    ("flip ≤ 0.05", "specular sphere", r"path \(4096 spp\)", "path 2 spp", "flip", Config(backend="path", spp=2)),
    ("flip ≤ 0.05", "teapot", r"mesh \(t = 32\)", "Flat at tessellation 6", "flip",
     Config(shading="flat", tessellation=6)),
    ("flip ≤ 0.05", "teapot", r"path \(4096 spp\)", "path 2 spp", "flip", Config(backend="path", spp=2)),
    ("rmse ≤ 0.005", "specular sphere", "analytic truth", "Gouraud at tessellation 128", "rmse",
     Config(shading="gouraud", tessellation=128)),
    ("rmse ≤ 0.005", "specular sphere", r"path \(4096 spp\)", "path 32 spp", "rmse", Config(backend="path", spp=32)),
    ("rmse ≤ 0.005", "teapot", r"mesh \(t = 32\)", "Phong at tessellation 24, perspective", "rmse",
     Config(tessellation=24, interp="perspective")),
    ("rmse ≤ 0.005", "teapot", r"path \(4096 spp\)", "path 128 spp", "rmse", Config(backend="path", spp=128)),
]


@pytest.mark.parametrize(("budget", "scene", "against", "label", "metric", "config"), BUDGET_ROWS,
                         ids=[f"{r[0]}-{r[1]}-{r[3]}" for r in BUDGET_ROWS])
def test_the_readmes_budget_table_errors_are_what_those_configs_measure(monkeypatch, budget, scene, against, label,
                                                                         metric, config):
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    (value,) = stated(rf"\| {budget} \| {scene} \| {against} \| {label} \| [\d.]+ \| [\d.]+ \| {metric} ([\d.]+) \|")
    assert_near(float(value), error(scene, config, metric))
