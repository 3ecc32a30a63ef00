"""``plugins.register()`` is idempotent per variant and follows variant changes."""

from __future__ import annotations

from pathlib import Path

import mitsuba as mi
import pytest

from harness import plugins
from harness.plugins import directional_light, phong, phong_integrator, point_light, spot_light

MODULES = (phong, point_light, spot_light, directional_light, phong_integrator)


def test_each_module_registers_the_plugin_named_after_it(variant):
    for module in MODULES:
        assert module.NAME == module.__name__.rsplit(".", 1)[1]
        obj = mi.load_dict({"type": module.NAME})
        assert isinstance(obj, module.plugin_class())


def test_names_lists_every_plugin_module():
    assert plugins.NAMES == tuple(module.NAME for module in MODULES)


def test_no_name_of_ours_is_one_of_mitsubas_plugins():
    """Mitsuba's own plugins (its lights ``point``, ``spot``, ``directional`` among them) are its shared libraries."""
    builtin = {library.name.partition(".")[0] for library in (Path(mi.__file__).parent / "plugins").iterdir()}
    assert {"point", "spot", "directional"} <= builtin
    assert builtin.isdisjoint(plugins.NAMES)


def test_register_twice_is_harmless_and_keeps_the_classes(variant):
    classes = [module.plugin_class() for module in MODULES]
    plugins.register()
    plugins.register()
    assert [module.plugin_class() for module in MODULES] == classes
    assert isinstance(mi.load_dict({"type": "phong"}), classes[0])


def test_switching_variants_registers_classes_of_the_new_variant(jit_variant):
    first = mi.load_dict({"type": "phong"})
    try:
        mi.set_variant("scalar_rgb")
        plugins.register()
        second = mi.load_dict({"type": "phong"})
        assert isinstance(second, mi.BSDF) and type(second) is not type(first)
    finally:
        mi.set_variant(jit_variant)
    assert isinstance(mi.load_dict({"type": "phong"}), type(first))  # still registered for the first variant


def test_spectral_variants_are_rejected(variant):
    try:
        mi.set_variant("scalar_spectral")
        with pytest.raises(ValueError, match="'scalar_spectral' is not supported"):
            plugins.register()
    finally:
        mi.set_variant(variant)
