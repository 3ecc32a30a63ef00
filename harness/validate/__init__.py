"""Validate any renderer's flat / Gouraud / Phong images against the references, through a command line.

``harness validate --cmd "RENDERER {scene} {out} --shading {shading}"`` exports every scene
(:mod:`harness.export`), runs the command once per scene and shading mode, reads the image it wrote at
``{out}`` (EXR, PNG or ``.npy``) and judges it (:func:`judge`):

- against the Mitsuba reference of the *same mesh* (``geometry="mesh"``: the exported triangles and vertex
  normals, Phong-shaded per pixel) and against the analytic truth (``geometry="analytic"``); both are
  reported, the thresholds apply to one of them (``against``, the same-mesh one by default);
- next to the harness's own rasterizer with the same shading mode (``ours``), which shows what the shading
  method itself costs. Default thresholds (no ``--fail-above``): on each of :data:`DEFAULT_CHECK_MASKS`,
  ``rmse <= BASELINE_FACTOR × ours + display floor`` (:func:`default_thresholds`);
- for what the metrics do not say: a crash (exit status and the last lines of stderr), a timeout, a missing,
  unreadable or wrongly sized image, NaNs, a black image, and an image that is upside down, mirrored
  left-right or both (:data:`ORIENTATIONS`): it is much closer to ours once flipped back. The failure is
  named, and located (:func:`locate`): in the highlight, at the self-occlusion edges or the silhouettes, on
  the background or across the shading;
- for what real renderers do: display-referred output, clipped and quantised (:mod:`.display`: detected, or
  given as ``output_range`` / ``bits``; the references are transformed alike, so that a correct 8-bit renderer
  passes, and the clipped pixels are a mask of their own); shadows per light (:mod:`.shadows`: missing, where
  the reference has none, or shifted), from the references' per-light shadow AOVs; and how the image was
  really made (:mod:`.methods`), each factor of its pipeline fitted on its own against our images of each
  pipeline (:mod:`.pipelines`): the transfer curve, clamps of the terms, the viewer, an exponent limit, the
  shading method (flat per triangle, per pixel or at the provoking vertex, Gouraud and Phong in screen space or
  perspective-correct), the specular model, the gating of the specular term. The case is judged through the
  display and clamps found, and an image made otherwise than the scene says fails with that diagnosis
  (``require_method=False`` reports it only).

Placeholders of ``--cmd`` (:data:`PLACEHOLDERS`): ``{scene}`` the exported ``scene.json``, ``{scene_dir}`` its
folder, ``{out}`` the image to write, ``{shading}``, ``{width}``, ``{height}``, ``{name}`` (the scene's name),
``{python}`` the Python interpreter running the harness;
``{{`` and ``}}`` are literal braces. The command is split like a shell would (:func:`shlex.split`) and run
without a shell, in its own process group, which a timeout kills entirely.

References come from a reference set (``--refs DIR``, built by ``harness refs build --geometry both``) or are
rendered with Mitsuba once and cached by scene content (:func:`load_reference`, ``--cache``).
"""

from harness.validate.diagnose import LOBE_FRACTION, ORIENTATIONS, locate, orientation
from harness.validate.display import Display, display_for
from harness.validate.judge import BASELINE_FACTOR, DEFAULT_CHECK_MASKS, Check, Verdict, default_thresholds, judge
from harness.validate.junit import write_junit
from harness.validate.methods import Factor, Identification, PipelineRenders, candidates, identify
from harness.validate.pipelines import Frame, Pipeline, render_pipeline
from harness.validate.references import (
    CACHE_ENV,
    DEFAULT_CACHE,
    Reference,
    cache_dir_default,
    cache_path,
    load_reference,
)
from harness.validate.runner import (
    DEFAULT_TIMEOUT,
    PLACEHOLDERS,
    Case,
    Run,
    check_command,
    run_command,
    validate,
    write_failure_maps,
)
from harness.validate.shadows import ShadowFinding, shadow_aovs, shadow_findings

__all__ = ["BASELINE_FACTOR", "CACHE_ENV", "Case", "Check", "DEFAULT_CACHE", "DEFAULT_CHECK_MASKS", "DEFAULT_TIMEOUT",
           "Display", "Factor", "Frame", "Identification", "LOBE_FRACTION", "ORIENTATIONS", "PLACEHOLDERS", "Pipeline",
           "PipelineRenders", "Reference", "Run", "ShadowFinding", "Verdict", "cache_dir_default", "cache_path",
           "candidates", "check_command", "default_thresholds", "display_for", "identify", "judge", "load_reference",
           "locate", "orientation", "render_pipeline", "run_command", "shadow_aovs", "shadow_findings", "validate",
           "write_failure_maps", "write_junit"]
