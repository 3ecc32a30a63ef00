"""Check your renderer's images against the references from your own test suite.

>>> from harness.testing import assert_image_matches
>>> assert_image_matches(image, scene="specular_sphere", shading="phong", size=(64, 48))  # doctest: +SKIP
>>> assert_image_matches(image, scene="teapot", shading="flat", rmse__interior=0.05)  # doctest: +SKIP

The reference (Mitsuba, the same mesh as ``harness export`` writes, or the analytic truth) is rendered the
first time and cached under :func:`settings`'s ``cache_dir`` (``$HARNESS_CACHE`` or ``.harness-cache``), named
by the scene's content hash. The judgement is :func:`harness.validate.judge`'s: without thresholds, the RMSE
on the interior and highlight masks may be at most twice the harness rasterizer's for the same shading mode
(plus 8-bit display rounding); an upside-down or mirrored image is named as such. On failure the reference,
the image and error maps are written to ``maps_dir`` and the :class:`AssertionError` says where.

The pytest plugin (:mod:`harness.pytest_plugin`) sets the cache from ``--harness-cache`` and rebuilds the
references with ``--harness-regenerate``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from harness.text import fmt


@dataclasses.dataclass(frozen=True)
class Settings:
    """Where references are cached (None: :func:`harness.validate.cache_dir_default`), whether to render them
    again (once per process each), and where failures write their maps (None: ``<cache>/failures``)."""

    cache_dir: Path | None = None
    regenerate: bool = False
    maps_dir: Path | None = None


_settings = Settings()
_regenerated: set[Path] = set()


def settings() -> Settings:
    """The current :class:`Settings`."""
    return _settings


def configure(new: Settings | None = None, **changes) -> Settings:
    """Replace the settings (a :class:`Settings`, or some fields by keyword); return the previous ones.

    Raises
    ------
    TypeError
        For a keyword that is not a field of :class:`Settings`.
    """
    global _settings
    previous = _settings
    base = new if new is not None else _settings
    _settings = dataclasses.replace(base, **{k: Path(v) if k.endswith("_dir") and v is not None else v
                                             for k, v in changes.items()})
    if new is not None or changes.get("regenerate"):
        _regenerated.clear()
    return previous


def reference_image(scene, *, geometry: str = "mesh", size: tuple[int, int] | None = None):
    """The reference (:class:`harness.validate.Reference`: ``rgb``, ``aovs``, ``path``) of a scene.

    Parameters
    ----------
    scene
        A scene file, a canonical scene name or a Scene.
    geometry : {"mesh", "analytic"}
        The exported triangles, or the exact shapes.
    size
        (width, height) instead of the scene's resolution.
    """
    from harness.scene.catalog import resolve_scene, with_size
    from harness.validate import cache_path, load_reference

    resolved = with_size(resolve_scene(scene), size)
    path = cache_path(resolved, geometry, _settings.cache_dir)
    regenerate = _settings.regenerate and path not in _regenerated
    reference = load_reference(resolved, geometry, cache_dir=_settings.cache_dir, regenerate=regenerate)
    _regenerated.add(path)
    return reference


def _thresholds(keywords: dict) -> list[tuple[str, str, float]] | None:
    """``rmse=0.01`` / ``rmse__interior=0.01`` -> ``[("rmse", "all" / "interior", 0.01)]``."""
    from harness.errors import ParameterError
    from harness.metrics.thresholds import threshold

    if not keywords:
        return None
    out = []
    for name, value in keywords.items():
        metric, _, mask = name.partition("__")
        try:
            out.append(threshold(metric, mask or "all", value, label=f"{name}={value!r}"))
        except ParameterError as exc:
            raise ValueError(f"{name}={value!r}: {exc.message} (thresholds are METRIC=VALUE or METRIC__MASK=VALUE)") \
                from None
    return out


def _message(title: str, verdict, maps: Path | None) -> str:
    lines = [title]
    if verdict.checks:
        lines.append(f"  {'check':<22}{'value':>12}{'ours':>12}{'limit':>12}{'other ref':>12}{'(ours)':>12}")
        for check in verdict.checks:
            other, other_ours = verdict.other.get(check.key, (None, None))
            cells = [fmt(v) for v in (check.value, check.ours, check.limit, other, other_ours)]
            lines.append(f"  {check.key:<22}" + "".join(f"{c:>12}" for c in cells))
    lines += [f"  FAIL {failure}" for failure in verdict.failures]
    if maps is not None:
        lines.append(f"  reference, test and error maps: {maps}")
    return "\n".join(lines)




def assert_image_matches(image, *, scene, shading: str, against: str = "mesh",
                         size: tuple[int, int] | None = None, maps_dir: str | Path | None = None,
                         **thresholds: float):
    """Assert that ``image`` is a correct ``shading`` rendering of ``scene``; return the verdict.

    Parameters
    ----------
    image
        Linear RGB (H, W, 3) array, or an image file (.exr, .npy; .png is compared as 8-bit sRGB).
    scene
        A scene file, a canonical scene name or a Scene.
    shading : {"flat", "gouraud", "phong"}
        The method the image claims (it picks the harness rasterizer's image that calibrates the default
        thresholds and tells a flipped image from a wrongly shaded one).
    against : {"mesh", "analytic"}
        The reference the thresholds apply to (the other is reported).
    size
        (width, height) instead of the scene's resolution; the image must have it.
    maps_dir
        Where a failure writes its maps (default: the settings', else ``<cache>/failures``), in a sub-folder
        ``<scene>-<shading>``.
    **thresholds
        ``METRIC=VALUE`` (whole image) or ``METRIC__MASK=VALUE`` (e.g. ``rmse__highlight=0.02``; ``psnr`` and
        ``ssim`` fail below VALUE, the others above). Default: :func:`harness.validate.default_thresholds`.

    Returns
    -------
    harness.validate.Verdict

    Raises
    ------
    AssertionError
        When the image fails; the message has the metric table and the folder of the maps.
    ValueError
        For an unknown shading, geometry or threshold.
    """
    from harness.imageio import read_image
    from harness.raster import render
    from harness.scene.catalog import resolve_scene, with_size
    from harness.validate import cache_dir_default, judge, write_failure_maps
    from harness.vocabulary import GEOMETRIES, SHADINGS

    if shading not in SHADINGS:
        raise ValueError(f"shading: must be one of {SHADINGS}, got {shading!r}")
    if against not in GEOMETRIES:
        raise ValueError(f"against: must be one of {GEOMETRIES}, got {against!r}")
    limits = _thresholds(thresholds)
    resolved = with_size(resolve_scene(scene), size)
    ldr = False
    if isinstance(image, str | Path):
        ldr = Path(image).suffix.lower() == ".png"
        image, _ = read_image(image)
    refs = {g: reference_image(resolved, geometry=g) for g in GEOMETRIES}
    ours = render(resolved, shading=shading).rgb.astype(np.float64)
    other = "analytic" if against == "mesh" else "mesh"
    verdict = judge(np.asarray(image), refs[against], ours, other=refs[other], thresholds=limits, ldr=ldr,
                    scene=resolved, shading=shading)
    if verdict.passed:
        return verdict
    maps = None
    if verdict.reports:
        default = Path(_settings.cache_dir or cache_dir_default()) / "failures"
        root = Path(maps_dir or _settings.maps_dir or default)
        maps = root / f"{resolved.name}-{shading}"
        maps.mkdir(parents=True, exist_ok=True)
        write_failure_maps(maps, np.asarray(image, dtype=np.float64), refs[against], ours, verdict.transform)
    title = (f"the image is not a correct {shading} rendering of {resolved.name} (thresholds against the "
             f"{against} reference): {verdict.diagnosis}")
    raise AssertionError(_message(title, verdict, maps))
