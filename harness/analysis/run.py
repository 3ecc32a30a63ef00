"""``harness artefacts SCENE``: every artefact analysis of one scene, written to one folder."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from harness.analysis.flat import analyse_flat
from harness.analysis.highlights import EXPONENTS, ORIENTATIONS, TESSELLATIONS, analyse_highlights
from harness.analysis.mach import Viewing, analyse_mach_bands
from harness.analysis.polygons import polygon_map
from harness.jsonio import jsonable, write_json
from harness.scene import load_scene
from harness.vocabulary import SHADINGS

#: The rasterizer's shadings this analysis knows.


def run_artefacts(scene_path: str | os.PathLike, out_dir: str | os.PathLike, *,
                  shadings: Sequence[str] = SHADINGS, progress: Callable[[str], None] | None = None,
                  tessellations: Sequence[int] = TESSELLATIONS, exponents: Sequence[float] = EXPONENTS,
                  orientations: int = ORIENTATIONS, viewing: Viewing | None = None,
                  study: bool = True, size: tuple[int, int] | None = None) -> dict:
    """Mach bands, highlights and flat-shading errors of a scene's raster renders against Mitsuba.

    Parameters
    ----------
    scene_path
        A scene TOML file.
    out_dir
        Created if missing; receives ``artefacts.json`` (everything returned), ``mach.json``,
        ``highlights.json``, ``flat.json`` (with "flat" among ``shadings``) and their PNG figures.
    shadings
        Raster shadings to analyse (each rendered once at the scene's own tessellation).
    progress
        Called with a short message before each stage.
    tessellations, exponents, orientations
        The highlight sweep (:func:`harness.analysis.highlights.highlight_sweep`).
    viewing
        Observer of the perceptual Mach-band measure (default: 67 pixels per degree).
    study
        Run the scene-independent flat-shading assumption study (with "flat" among ``shadings``).
    size
        (width, height) to render the scene at instead of its own resolution
        (:func:`harness.scene.catalog.with_size`); the study keeps its own.

    Returns
    -------
    dict
        JSON-able: ``scene``, ``scene_file`` (relative to ``out_dir``), ``width`` and ``height`` (the
        resolution analysed), ``shadings``, ``mach``, ``highlights``, ``flat`` (None without "flat") and
        ``files`` (names in ``out_dir``).

    Raises
    ------
    ValueError
        If ``shadings`` is empty, repeats a shading or names an unknown one, or the highlight sweep's grid is
        empty or invalid; before anything is written.
    harness.errors.SceneError
        If the scene file is invalid.
    harness.errors.ParameterError
        Naming ``size`` for a resolution below 1 pixel or beyond the scene format's caps.
    """
    shadings = list(shadings)
    unknown = [s for s in shadings if s not in SHADINGS]
    if not shadings or unknown or len(set(shadings)) != len(shadings):
        raise ValueError(f"shadings: must be distinct names from {SHADINGS}, got {shadings}")
    # The highlight sweep's own checks come after the Mach-band files are written: check its grid first.
    if isinstance(orientations, bool) or not isinstance(orientations, int) or orientations < 1:
        raise ValueError(f"orientations: must be an integer >= 1, got {orientations!r}")
    if not tessellations or min(tessellations) < 1:
        raise ValueError(f"tessellations: need one or more integers >= 1, got {list(tessellations)}")
    if not exponents:
        raise ValueError("exponents: need at least one exponent")
    def say(message: str) -> None:
        if progress:
            progress(message)

    from harness.scene.catalog import with_size

    scene = with_size(load_scene(scene_path), size)
    final = Path(out_dir)
    # Every file is written in a folder beside out_dir (in its nearest existing ancestor) and moved in at the end:
    # a stage that fails (an exponent whose highlight underflows, an interrupt) leaves nothing half-written.
    ancestor = next(p for p in (final, *final.parents) if p.is_dir())
    out = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=ancestor))
    try:
        result = _run(scene, out, final, shadings, say, tessellations, exponents, orientations, viewing, study,
                      progress)
        final.mkdir(parents=True, exist_ok=True)
        for written in out.iterdir():
            os.replace(written, final / written.name)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return result


def _run(scene, out: Path, final: Path, shadings, say, tessellations, exponents, orientations, viewing, study,
         progress) -> dict:
    """The stages of :func:`run_artefacts`, writing into ``out`` (the files will live in ``final``)."""
    from harness.mitsuba.render import render_scene
    from harness.raster import render

    say("rendering the analytic reference")
    reference = render_scene(scene, geometry="analytic")
    say(f"rasterizing: {', '.join(shadings)}")
    renders = {shading: render(scene, shading=shading) for shading in shadings}
    polygons = polygon_map(scene)
    say("Mach bands")
    mach = analyse_mach_bands(reference, renders, polygons, out, viewing)
    say("highlights")
    highlights = analyse_highlights(scene, reference, renders, out, tessellations=tessellations,
                                    exponents=exponents, orientations=orientations, progress=progress)
    flat = None
    if "flat" in shadings:
        say("flat shading")
        reference_mesh = render_scene(scene, geometry="mesh")
        flat = analyse_flat(scene, renders["flat"], reference, reference_mesh, polygons, out, study=study,
                            progress=progress)
    files = ["mach.json", *mach["figures"], "highlights.json", *highlights["figures"]]
    if flat is not None:
        files += ["flat.json", *flat["figures"]]
    result = jsonable({"scene": scene.name, "scene_file": os.path.relpath(Path(scene.file).resolve(), final.resolve()),
                       "width": scene.camera.width, "height": scene.camera.height, "shadings": shadings,
                       "reference": {"geometry": "analytic", "variant": reference.variant},
                       "mach": mach, "highlights": highlights, "flat": flat,
                       "files": ["artefacts.json", *files]})
    write_json(out / "artefacts.json", result, sort_keys=False)
    return result
