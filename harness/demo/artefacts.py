"""The demo's artefact stage: Mach bands, highlights and flat shading's assumptions, trimmed to minutes."""

from __future__ import annotations

from pathlib import Path

from harness.demo._folder import relative
from harness.demo.stages import Stages

#: Artefact analyses the demo runs (scene, what it shows); the highlight sweep is trimmed to keep the demo
#: to minutes: fewer tessellations and sphere orientations than `harness artefacts` uses.
ARTEFACT_SCENES = ("mach_cylinder", "specular_sphere")
DEMO_TESSELLATIONS = (4, 6, 8, 12, 16, 24, 32, 48)
DEMO_EXPONENTS = (10.0, 60.0, 300.0)
DEMO_ORIENTATIONS = 4


def run_artefact_analyses(out: Path, scenes_dir: Path, stages: Stages,
                          sizes: dict[str, tuple[int, int] | None] | None = None) -> list[dict]:
    """The artefact analyses of :data:`ARTEFACT_SCENES`, each at ``sizes[str(scene file)]`` (None or absent:
    its own resolution)."""
    from harness.analysis.run import run_artefacts

    advance = stages.stage("artefact analyses", len(ARTEFACT_SCENES))
    results = {}
    for name in ARTEFACT_SCENES:
        scene_file = scenes_dir / f"{name}.toml"
        results[name] = run_artefacts(scene_file, out / "artefacts" / name,
                                      tessellations=DEMO_TESSELLATIONS, exponents=DEMO_EXPONENTS,
                                      orientations=DEMO_ORIENTATIONS, study=name == "mach_cylinder",
                                      size=(sizes or {}).get(str(scene_file)))
        advance()
    return _artefact_sections(out, results)


def _artefact_sections(out: Path, results: dict) -> list[dict]:
    sections = []
    mach = results["mach_cylinder"]
    folder = out / "artefacts" / "mach_cylinder"
    rows = []
    for shading, m in mach["mach"]["shadings"].items():
        rows.append([shading, m["gradient_jump"]["mean"], m["gradient_jump"]["max"], m["band"]["mean"],
                     m["band"]["max"]])
    viewing = mach["mach"]["viewing"]
    sections.append({
        "id": "mach-bands", "title": "Mach bands",
        "text": ("Gouraud shading makes the intensity continuous across polygon edges but not its derivative; "
                 "the eye's lateral inhibition exaggerates the kink into bright and dark bands. The gradient "
                 "jump is the change of slope across rasterized edges (luminance per pixel) in excess of the "
                 "reference's at the same pixels; the band strength is a centre-surround (difference of "
                 f"Gaussians) response on CIE L*, at {viewing['pixels_per_degree']:g} pixels per degree "
                 f"(centre {viewing['centre_arcmin']:g}′, surround {viewing['surround_arcmin']:g}′), "
                 "test minus reference, near edges."),
        "figures": [{"png": relative(folder / f, out), "caption": f} for f in mach["mach"]["figures"]],
        "tables": [{"title": "mach_cylinder: edge artefacts", "columns": ["shading", "gradient jump mean",
                                                                         "gradient jump max", "band ΔL* mean",
                                                                         "band ΔL* max"], "rows": rows}],
    })
    spec = results["specular_sphere"]
    folder = out / "artefacts" / "specular_sphere"
    hl = spec["highlights"]
    sections.append({
        "id": "highlights", "title": "Highlights",
        "text": ("The seed: Gouraud shading misses or smears highlights when the polygon count is low, since "
                 "the highlight exists only where a vertex catches it. Loss = 1 − peak(test)/peak(reference), "
                 "averaged over sphere orientations; the shift is the highlight centroid's distance in pixels."),
        "figures": [{"png": relative(folder / f, out), "caption": f} for f in hl["figures"]],
        "tables": _highlight_tables(hl),
    })
    flat = mach.get("flat")
    if flat:
        folder = out / "artefacts" / "mach_cylinder"
        sections.append({
            "id": "flat-shading", "title": "Flat shading and its assumptions",
            "text": ("Flat shading is exact only when the polygon is the true surface and light and viewer are "
                     "far away (N·L, V·R constant over the polygon). The study renders a faceted sphere as each "
                     "assumption is broken in turn."),
            "figures": [{"png": relative(folder / f, out), "caption": f} for f in flat["figures"]],
        })
    return sections


def _highlight_tables(hl: dict) -> list[dict]:
    sweep = hl.get("sweep")
    if not sweep:
        return []
    rows = []
    for shading, by_n in sweep["results"].items():
        for n, entries in by_n.items():
            for e in entries:
                m = e.get("averaged") or e["single"]
                rows.append([shading, float(n), e["tessellation"], m["loss"], m["centroid_shift_px"],
                             m["area_ratio"]])
    return [{"title": f"Highlight against tessellation and exponent (mean over {sweep['orientations']} "
                      "orientations)", "columns": ["shading", "n", "tessellation", "loss", "centroid shift px",
                                                   "area ratio"], "rows": rows}]
