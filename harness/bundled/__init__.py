"""The files the harness ships besides its code: the bundled scenes and the canonical reference set.

They are the repository's ``scenes/`` and ``reference/`` folders (the project's layout). In a checkout this
package holds links to them; a wheel holds copies (package data, ``pyproject.toml``). Either way they are found
here, so that every verb works from any folder after ``pip install .``. Paths are resolved: in a checkout they
name the repository's folders themselves (``scenes/teapot.toml`` from its root).
"""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).parent

#: The bundled scenes (``teapot`` names ``SCENES_DIR / "teapot.toml"``).
SCENES_DIR = (_HERE / "scenes").resolve()
#: The committed reference set of the canonical scenes, with its manifest.
CANONICAL_REFERENCES = (_HERE / "reference" / "canonical").resolve()
