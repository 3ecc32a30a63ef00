"""Bad parameters are rejected on construction with a message naming the plugin and the parameter."""

from __future__ import annotations

import math

import mitsuba as mi
import pytest

import harness.plugins.loading
from harness import plugins

INVALID = [
    ({"type": "phong", "roughness": 0.1}, r"phong: unknown parameter 'roughness'; valid parameters are ka, kd"),
    ({"type": "phong", "n": -1.0}, r"phong: parameter 'n' must be a finite number >= 0, got -1.0"),
    ({"type": "phong", "n": math.nan}, r"phong: parameter 'n' must be a finite number >= 0, got nan"),
    ({"type": "phong", "kd": [0.5, -0.1, 0.2]}, r"phong: parameter 'kd' must have finite components >= 0"),
    ({"type": "phong", "ks": [0.5, math.inf, 0.2]}, r"phong: parameter 'ks' must have finite components"),
    ({"type": "phong", "kd": "red"}, r"phong: parameter 'kd' must be an RGB colour"),
    ({"type": "phong", "mode": "blinn"}, r"phong: parameter 'mode' must be one of 'classic', 'normalized'"),
    ({"type": "phong", "mode": "normalized", "kd": 0.7, "ks": 0.5}, r"phong: mode 'normalized' needs kd \+ ks <= 1"),
    ({"type": "phong", "object_id": -1}, r"phong: parameter 'object_id' must be an integer >= 0"),
    ({"type": "phong", "object_id": 1.5}, r"phong: parameter 'object_id' must be an integer"),
    ({"type": "point_light", "intensity": math.nan}, r"point_light: parameter 'intensity' must have finite"),
    ({"type": "point_light", "attenuation": [0, 0, 0]}, r"point_light: parameter 'attenuation' .* at least one"),
    ({"type": "point_light", "attenuation": [1, -1, 0]}, r"point_light: parameter 'attenuation' must be a finite"),
    ({"type": "point_light", "position": [0, math.inf, 0]}, r"point_light: parameter 'position' must be 3 finite"),
    ({"type": "point_light", "radius": 0.1}, r"point_light: unknown parameter 'radius'"),
    ({"type": "point_light", "shadows": 1}, r"point_light: parameter 'shadows' must be a boolean"),
    ({"type": "spot_light", "direction": [0, 0, 0]}, r"spot_light: parameter 'direction' must be a non-zero"),
    ({"type": "spot_light", "cutoff": 181.0}, r"spot_light: parameter 'cutoff' must be .* >= 0 and <= 180, got 181"),
    ({"type": "spot_light", "exponent": -2.0}, r"spot_light: parameter 'exponent' must be a finite number >= 0"),
    ({"type": "spot_light", "beam_width": 10.0}, r"spot_light: unknown parameter 'beam_width'"),
    ({"type": "directional_light", "direction": [0, 0, 0]}, r"directional_light: parameter 'direction' must be a non"),
    ({"type": "directional_light", "intensity": [1, math.inf, 1]}, r"directional_light: parameter 'intensity'"),
    ({"type": "directional_light", "scene_radius": 0.0}, r"directional_light: parameter 'scene_radius' .* > 0"),
    ({"type": "directional_light", "irradiance": 1.0}, r"directional_light: unknown parameter 'irradiance'"),
    ({"type": "phong_integrator", "hide_emitters": True}, r"phong_integrator: unknown parameter 'hide_emitters'"),
    ({"type": "phong_integrator", "mode": "whitted"}, r"phong_integrator: parameter 'mode' must be one of"),
    ({"type": "phong_integrator", "max_depth": 0}, r"phong_integrator: parameter 'max_depth' must be an integer >= 1"),
    ({"type": "phong_integrator", "ambient": -0.5}, r"phong_integrator: parameter 'ambient' must have finite"),
    ({"type": "phong_integrator", "aovs": "yes"}, r"phong_integrator: parameter 'aovs' must be a boolean"),
]


@pytest.mark.parametrize(("spec", "message"), INVALID, ids=lambda x: x["type"] if isinstance(x, dict) else "")
def test_invalid_parameters_raise_value_error_naming_plugin_and_parameter(variant, spec, message):
    with pytest.raises(ValueError, match=message):
        harness.plugins.loading.load_dict(spec)


@pytest.mark.parametrize("name", plugins.NAMES)
def test_every_plugin_of_ours_reports_its_errors_as_value_error(variant, name):
    """load_dict finds a message by its plugin's name (:data:`plugins.NAMES`), in a scene too."""
    with pytest.raises(ValueError, match=rf"^{name}: unknown parameter 'no_such_key'"):
        harness.plugins.loading.load_dict({"type": name, "no_such_key": 1.0})
    with pytest.raises(ValueError, match=rf"^{name}: unknown parameter .* \(scene node 'child'\)"):
        harness.plugins.loading.load_dict({"type": "scene", "child": {"type": name, "no_such_key": 1.0}})


def test_errors_inside_a_scene_name_the_scene_node(variant):
    scene = {"type": "scene", "ball": {"type": "sphere", "bsdf": {"type": "phong", "n": -3.0}}}
    with pytest.raises(ValueError, match=r"phong: parameter 'n' .* \(scene node 'ball.bsdf'\)"):
        harness.plugins.loading.load_dict(scene)
    # what harness.plugins.loading.load_dict exists for: Mitsuba reports the plugin's ValueError as a RuntimeError
    with pytest.raises(RuntimeError, match=r"ValueError: phong: parameter 'n'"):
        mi.load_dict(scene)


def test_other_loading_errors_pass_through_unchanged(variant):
    with pytest.raises(RuntimeError, match="no_such_plugin"):
        harness.plugins.loading.load_dict({"type": "no_such_plugin"})


def test_valid_edge_values_are_accepted(variant):
    for spec in ({"type": "phong", "n": 0.0, "kd": 0.0}, {"type": "phong", "mode": "normalized", "kd": 0.4, "ks": 0.6},
                 {"type": "spot_light", "cutoff": 0.0}, {"type": "spot_light", "cutoff": 180.0},
                 {"type": "point_light", "attenuation": [0, 0, 1e-9]}, {"type": "phong_integrator", "max_depth": 1}):
        assert harness.plugins.loading.load_dict(spec) is not None
