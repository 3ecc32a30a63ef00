"""``harness demo``: the main job. References, all shadings, comparisons, artefacts, a short sweep, a report.

Everything goes under one folder (default ``out/demo``)::

    reference/                 the canonical reference set (analytic + mesh geometry), resumable
    renders/<scene>/<shading>.exr|png   rasterizer output
    compare/<scene>/…          error heat maps (EXR + PNG) and metrics.json
    artefacts/<scene>/…        Mach-band, highlight and flat-shading analyses (JSON + figures)
    sweep/…                    the quick speed/accuracy sweep (results.jsonl, sweep.csv/json, Pareto plots)
    inverse/…                  the photometric-stereo and material-fit accuracy study
    index.html                 the report (opens from disk)

A rerun reuses the reference set and the sweep's measurements (only missing or stale items are redone) and
recomputes the rest.

``size`` (width, height) or ``scale`` (a factor on each scene's own width and height) renders the canonical
scenes at another resolution: the reference set (rendered for that resolution: a set of another resolution in
the folder is rendered again, as for an edited scene), the rasterizer's renders, the comparisons and the
artefact analyses. The sweep, the render plans, the stability cases and the inverse study measure at their own
resolutions. ``summary.json`` and the report say the resolution of every scene.

:func:`run_demo` (:mod:`harness.demo.run`) runs the stages in order, one module each: :mod:`~harness.demo.
references`, :mod:`~harness.demo.renders` (renders and comparisons), :mod:`~harness.demo.artefacts`,
:mod:`~harness.demo.sweep`, :mod:`~harness.demo.plans`, :mod:`~harness.demo.stability` and
:mod:`~harness.demo.inverse`; :mod:`~harness.demo.stages` tells ``progress`` how far each is. What the report
calls the model's parts is :mod:`harness.report.labels`'.
"""

from harness.demo.run import run_demo, scene_sizes
from harness.demo.stages import Progress, Stages

__all__ = ["Progress", "Stages", "run_demo", "scene_sizes"]
