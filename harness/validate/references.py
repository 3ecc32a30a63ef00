"""The references a renderer is judged against: from a reference set, from the cache, or rendered now.

A reference is Mitsuba's render of the scene in one geometry (``mesh``: the exported triangles, or
``analytic``: the exact shapes), cached by the scene's content hash so that an edited scene never meets a stale
one.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.errors import ParameterError, UserError
from harness.paths import safe_name
from harness.vocabulary import GEOMETRIES, REFERENCE_CACHE, REFERENCE_CACHE_ENV

#: Where references are cached when neither ``cache_dir`` nor ``$HARNESS_CACHE`` says otherwise.
DEFAULT_CACHE = REFERENCE_CACHE
CACHE_ENV = REFERENCE_CACHE_ENV


@dataclass
class Reference:
    """A reference image: linear RGB (H, W, 3) float64, its AOV channels, the file it lives in.

    References loaded by :func:`load_reference` carry per-light shadow AOVs ``shadow.<k>`` and
    ``shadow_uncertain`` (:func:`harness.validate.shadows.shadow_aovs`) where the scene has lights with shadows.
    """

    rgb: np.ndarray
    aovs: dict[str, np.ndarray]
    path: Path
    geometry: str
    _masks: dict | None = field(default=None, repr=False)

    @property
    def masks(self) -> dict[str, np.ndarray]:
        """:func:`harness.metrics.standard_masks` of the AOVs."""
        if self._masks is None:
            from harness.metrics import standard_masks

            self._masks = standard_masks(self.aovs)
        return self._masks


def cache_dir_default() -> Path:
    """``$HARNESS_CACHE`` or ``./.harness-cache``."""
    return Path(os.environ.get(CACHE_ENV) or DEFAULT_CACHE)


def cache_path(scene, geometry: str, cache_dir: str | Path | None = None) -> Path:
    """Where :func:`load_reference` keeps the reference of ``scene``: named by its content hash."""
    name = f"{safe_name(scene.name)}@{geometry}-{scene.content_hash()[:16]}.exr"
    return Path(cache_dir or cache_dir_default()) / name


def load_reference(scene, geometry: str = "mesh", *, cache_dir: str | Path | None = None,
                   refs_dir: str | Path | None = None, regenerate: bool = False) -> Reference:
    """The Mitsuba reference of ``scene``: from a reference set, from the cache, or rendered now (and cached).

    Parameters
    ----------
    scene
        The scene model (its camera's resolution is the reference's).
    geometry : {"mesh", "analytic"}
        The rasterizer's triangles (the same mesh a renderer gets from the export) or the exact shapes.
    cache_dir
        The cache folder (default :func:`cache_dir_default`). A cached file is used when it is readable; its
        name carries the scene's content hash, so an edited scene never meets a stale reference.
    refs_dir
        A reference set (``harness refs build --geometry both``) to take the reference from instead.
    regenerate
        Render again even when cached.

    Raises
    ------
    ValueError
        For an unknown ``geometry``.
    harness.errors.UserError
        When ``refs_dir`` lacks the item or holds it for another version (or resolution) of the scene.
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry: must be one of {GEOMETRIES}, got {geometry!r}")
    from harness.imageio import read_image

    if refs_dir is not None:
        path = _reference_set_item(scene, geometry, Path(refs_dir))
        rgb, aovs = read_image(path)
        return _with_shadows(scene, Reference(rgb, aovs, path, geometry))
    path = cache_path(scene, geometry, cache_dir)
    if path.is_file() and not regenerate:
        try:
            rgb, aovs = read_image(path)
            return _with_shadows(scene, Reference(rgb, aovs, path, geometry))
        except UserError:  # a damaged cache entry is rendered again
            pass
    from harness.imageio import write_exr_image
    from harness.mitsuba.render import render_scene

    result = render_scene(scene, geometry=geometry)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_exr_image(path, result.rgb, result.aovs, metadata={"scene_hash": scene.content_hash(),
                                                             "geometry": geometry, "variant": result.variant})
    rgb, aovs = read_image(path)  # exactly what a later cached read gives
    return _with_shadows(scene, Reference(rgb, aovs, path, geometry))


def _with_shadows(scene, reference: Reference) -> Reference:
    from harness.validate.shadows import shadow_aovs

    reference.aovs.update(shadow_aovs(scene, reference.aovs, reference.geometry))
    return reference


def _reference_set_item(scene, geometry: str, refs_dir: Path) -> Path:
    from harness.refs import MANIFEST, Item

    key = Item(str(scene.file), "analytic" if geometry == "analytic" else "mesh").key
    rebuild = f"`harness refs build {scene.file} --geometry both --out {refs_dir}`"
    try:
        items = json.loads((refs_dir / MANIFEST).read_text())["items"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ParameterError("refs_dir", f"no readable reference-set manifest ({exc}); build it with {rebuild}",
                             value=str(refs_dir)) from None
    record = items.get(key)
    if not isinstance(record, dict):
        raise ParameterError("refs_dir", f"no item {key!r}; build it with {rebuild}", value=str(refs_dir))
    if record.get("scene_hash") != scene.content_hash():
        raise ParameterError("refs_dir", f"item {key!r} was rendered from another version of {scene.file} (or at "
                                         f"another size); rebuild it with {rebuild}", value=str(refs_dir))
    return refs_dir / f"{key}.exr"
