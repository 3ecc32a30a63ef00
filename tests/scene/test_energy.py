"""Path mode's energy scaling: kd and ks divided by their largest per-channel sum where it exceeds 1."""

from __future__ import annotations

import pytest

from harness.scene import load_scene
from harness.scene.energy import EnergyScale, energy_conserving, energy_scales


def test_teapot_porcelain_is_divided_by_its_red_sum(scenes_dir):
    scene = load_scene(scenes_dir / "teapot.toml")
    before = scene.materials["porcelain"]
    scaled, scales = energy_conserving(scene)
    assert scales == [EnergyScale("porcelain", pytest.approx(1.25), "R")]
    after = scaled.materials["porcelain"]
    assert after.kd == pytest.approx([d / 1.25 for d in before.kd])
    assert after.ks == pytest.approx([s / 1.25 for s in before.ks])
    assert (after.ka, after.n) == (before.ka, before.n)
    assert max(d + s for d, s in zip(after.kd, after.ks, strict=True)) == pytest.approx(1.0)


def test_materials_within_one_are_left_as_they_are(scenes_dir):
    scene = load_scene(scenes_dir / "diffuse_sphere.toml")
    assert energy_scales(scene) == []
    assert energy_conserving(scene) == (scene, [])


def test_description_names_material_sum_channel_and_factor():
    line = EnergyScale("porcelain", 1.25, "R").describe("scenes/teapot.toml")
    assert line == ("scenes/teapot.toml: materials.porcelain: kd + ks = 1.25 > 1 in channel R; path mode's "
                    "normalized BSDF needs <= 1, so kd and ks are divided by 1.25")
