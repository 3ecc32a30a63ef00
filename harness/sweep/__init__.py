"""The speed/accuracy trade-off, measured: each rendering knob's error against the ground truth and its time.

>>> from harness.sweep.run import run_sweep
>>> from harness.sweep.output import analyse, write_outputs
>>> model = run_sweep(["scenes/specular_sphere.toml"], "out/sweep", preset_name="quick")  # doctest: +SKIP
>>> files = write_outputs("out/sweep", analyse(model, budgets=[("flip", 0.05)]))  # doctest: +SKIP

Modules: :mod:`~harness.sweep.config` (configs and presets), :mod:`~harness.sweep.run` (references,
timing, resumable measurement), :mod:`~harness.sweep.analysis` (Pareto front, budget, sentences),
:mod:`~harness.sweep.output` (JSON, CSV, summary, plots), :mod:`harness.cli.sweep` (``harness sweep``).
This package itself holds only the names the command line offers, so that building the parser imports
neither the rasterizer nor matplotlib.
"""

from harness.registry import SWEEP_MASKS

#: Error metrics the sweep records (all: lower is better) and the masks it records them on.
METRICS = ("rmse", "mean_abs", "max_abs", "flip")
MASKS = SWEEP_MASKS
#: What a record's error is against: the analytic truth (raster configs) or a converged path render.
FAMILIES = ("truth", "path")
PRESETS = ("quick", "full")
#: How a config is timed (both, always): CPU time of the rendering thread, and wall time.
CLOCKS = ("cpu", "wall")
#: The canonical scenes swept by default: those whose objects are analytic, and the teapot (against its
#: finest mesh). The ambient-only sphere is left out: no shading mode changes it.
DEFAULT_SCENES = ("specular_sphere", "lowpoly_sphere", "diffuse_sphere", "mach_cylinder", "spot_floor",
                  "directional_scene", "teapot")
