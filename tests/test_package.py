"""The package ships what its verbs read: the plugins as ``harness.plugins`` and the bundled scenes and canonical
references as package data. (``.ci/wheel`` builds the wheel and runs verbs from it outside the checkout; these
checks catch a file the package data would leave out before CI does.)"""

from __future__ import annotations

import tomllib
from pathlib import Path

import harness
from harness import bundled

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_plugins_are_the_repositorys_plugins_folder_imported_as_harness_plugins():
    from harness import plugins

    assert Path(plugins.__file__).resolve() == ROOT / "plugins" / "__init__.py"
    assert PROJECT["tool"]["setuptools"]["packages"]["find"]["include"] == ["harness*"]  # no top-level plugins


def test_every_file_of_the_bundled_scenes_and_references_is_package_data():
    patterns = PROJECT["tool"]["setuptools"]["package-data"]["harness.bundled"]
    here = Path(bundled.__file__).parent
    shipped = {p for pattern in patterns for p in here.glob(pattern) if p.is_file()}
    wanted = {here / "scenes" / p.name for p in bundled.SCENES_DIR.glob("*.toml")}
    wanted |= {here / "reference" / p.relative_to(bundled.CANONICAL_REFERENCES.parent)
               for p in bundled.CANONICAL_REFERENCES.rglob("*") if p.is_file()}
    assert wanted and wanted <= shipped


def test_the_committed_manifest_names_its_scenes_relative_to_its_own_folder():
    """So that the set verifies wherever it lies with its scenes: in the checkout and in an installed wheel."""
    import json

    manifest = json.loads((bundled.CANONICAL_REFERENCES / "manifest.json").read_text())
    for record in manifest["items"].values():
        assert record["format"] >= 2
        assert (bundled.CANONICAL_REFERENCES / record["item"]["scene"]).resolve().parent == bundled.SCENES_DIR


def test_the_package_has_one_version():
    assert PROJECT["project"]["version"] == harness.__version__
