"""The bundled scenes, and the one way every verb and library function turns a scene argument into a scene.

A scene is given as a TOML file, as the name of a bundled scene in ``scenes/`` (``teapot``), or already loaded;
:func:`resolve_scene` takes all three. The *canonical* scenes (:data:`CANONICAL_SCENES`) mirror the seed's
figures; reference sets, the demo and validation default to them.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from harness.bundled import SCENES_DIR
from harness.errors import ParameterError, UserError
from harness.scene import model as m

#: The seed's figures, in the order the demo and the report show them.
CANONICAL_SCENES = ("ambient_sphere", "diffuse_sphere", "specular_sphere", "teapot", "spot_floor",
                    "lowpoly_sphere", "mach_cylinder", "directional_scene")


def canonical_scene_paths() -> list[Path]:
    """The canonical scene files, absolute."""
    return [SCENES_DIR / f"{name}.toml" for name in CANONICAL_SCENES]


def relative_to_cwd(path: Path) -> Path:
    """``path`` relative to the working directory where it lies below it (shorter in messages and records)."""
    return path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path


def scene_path(spec: str | Path) -> Path:
    """The scene file ``spec`` names: a TOML path, or the name of a scene in the ``scenes/`` folder (``teapot``).

    Raises
    ------
    harness.errors.UserError
        If ``spec`` is neither an existing file nor the name of a bundled scene.
    """
    path = Path(spec)
    if path.is_file():
        return path
    bundled = {p.stem: p for p in sorted(SCENES_DIR.glob("*.toml"))}
    if str(spec) in bundled:
        return relative_to_cwd(bundled[str(spec)])
    if path.suffix or len(path.parts) > 1:  # spelled as a file: say only that it is missing
        raise UserError(f"{spec}: no such scene file")
    raise UserError(f"{spec}: no such scene file, nor a bundled scene ({', '.join(bundled)})")


def scene_paths(specs) -> list[Path]:
    """:func:`scene_path` of each spec; the canonical scenes (relative to the working directory) when none."""
    if specs:
        return [scene_path(spec) for spec in specs]
    return [relative_to_cwd(p) for p in canonical_scene_paths()]


def resolve_scene(spec: str | Path | m.Scene) -> m.Scene:
    """A scene from a TOML path, the name of a bundled scene (:func:`scene_path`), or a Scene.

    Raises
    ------
    harness.errors.UserError
        If ``spec`` is neither an existing file nor the name of a bundled scene (or the file is invalid).
    """
    from harness.scene import load_scene

    if isinstance(spec, m.Scene):
        return spec
    return load_scene(scene_path(spec))


def with_size(scene: m.Scene, size: tuple[int, int] | None) -> m.Scene:
    """``scene`` with its camera's resolution replaced (the field of view along the width is kept).

    Raises
    ------
    harness.errors.ParameterError
        Naming ``size`` for a width or height below 1 or beyond the scene format's caps.
    """
    if size is None:
        return scene
    from harness.scene.load import check_resolution

    width, height = size
    if width < 1 or height < 1:
        raise ParameterError("size", f"width and height must be >= 1, got {width}x{height}")
    too_large = check_resolution(width, height)
    if too_large:
        raise ParameterError("size", too_large)
    camera = dataclasses.replace(scene.camera, width=int(width), height=int(height))
    return dataclasses.replace(scene, camera=camera)


def scaled_size(scene: m.Scene, factor: float) -> tuple[int, int]:
    """``scene``'s width and height times ``factor``, each rounded to the nearest integer (halves up) and at
    least 1.

    Raises
    ------
    harness.errors.ParameterError
        Naming ``scale`` for a factor that is not a finite number > 0, or one that takes the image beyond the
        scene format's caps (the same reason :func:`with_size` gives).
    """
    from harness.scene.load import MAX_SIDE, check_resolution

    if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not math.isfinite(factor) \
            or factor <= 0:
        raise ParameterError("scale", f"must be a finite number > 0, got {factor!r}")
    sides = []
    for name, side in (("width", scene.camera.width), ("height", scene.camera.height)):
        exact = side * float(factor)
        if not exact <= 2 * MAX_SIDE:  # (also inf) beyond any cap: said without a 300-digit integer
            got = f"{exact:.0f}" if exact < 1e15 else f"{exact:.4g}"
            raise ParameterError("scale", f"{name} must be <= {MAX_SIDE}, got {got}", value=f"{factor:g}")
        sides.append(max(1, math.floor(exact + 0.5)))
    width, height = sides
    too_large = check_resolution(width, height)
    if too_large:
        raise ParameterError("scale", too_large, value=f"{factor:g}")
    return width, height


def with_scale(scene: m.Scene, factor: float | None) -> m.Scene:
    """``scene`` with its camera's width and height multiplied by ``factor`` (:func:`scaled_size`; the field of
    view along the width is kept); ``None`` leaves it as it is.

    Raises
    ------
    harness.errors.ParameterError
        Naming ``scale`` (see :func:`scaled_size`).
    """
    if factor is None:
        return scene
    width, height = scaled_size(scene, factor)
    camera = dataclasses.replace(scene.camera, width=width, height=height)
    return dataclasses.replace(scene, camera=camera)


def resized(scene: m.Scene, *, size: tuple[int, int] | None = None, scale: float | None = None) -> m.Scene:
    """``scene`` at ``size`` (:func:`with_size`) or scaled by ``scale`` (:func:`with_scale`); as it is with
    neither.

    Raises
    ------
    harness.errors.ParameterError
        Naming ``scale`` when both are given, else as :func:`with_size` and :func:`with_scale` do.
    """
    if size is not None and scale is not None:
        raise ParameterError("scale", "give a size or a scale factor, not both")
    return with_scale(with_size(scene, size), scale)
