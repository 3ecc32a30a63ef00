"""shading-harness: how far is a rasterizer's shading from the truth, where does it go wrong, and what does
accuracy cost?

Layers, dependencies pointing down (``tests/test_architecture.py`` checks the README's picture of them). The
command line is the only top layer; nothing below it imports it, prints, or names a flag.

Top: :mod:`harness.cli` (``harness VERB [NOUN] …``: one module per verb family, tables, exit codes).

Applications, on the core:

- :mod:`harness.demo`         the main job: references, every shading, comparisons, analyses, the report
- :mod:`harness.report`       a report model -> static HTML (screenshot-tested in headless Chromium)
- :mod:`harness.analysis`     shading artefacts: Mach bands, highlights, flat shading's assumptions
- :mod:`harness.sweep`        speed against accuracy: each knob's error and time, Pareto fronts, budgets
- :mod:`harness.stability`    the extremes, both backends and precisions, judged by the error model
- :mod:`harness.inverse`      normals and materials from images (photometric stereo, fitting by rendering)
- :mod:`harness.export`       a scene for someone else's renderer (meshes, materials, lights, camera)
- :mod:`harness.validate`     another renderer's images against the references, with a diagnosis (display-
                               referred output, shadows per light, the shading method it really used)
- :mod:`harness.testing`      the same checks from a user's test suite; :mod:`harness.pytest_plugin` wraps it
- :mod:`harness.refs`         reference sets: manifest, build, resume, verify, re-render; run by
                               :mod:`harness.executors`
- :mod:`harness.bench`        benchmarks, as ratios against a baseline of the same run

Core, in the order data flows through it:

- :mod:`harness.scene`        TOML scene files -> a validated, typed model (the single source of truth)
- :mod:`harness.plan`         what a scene needs rendered (colour flavour, lights, terms, shadow rays, samples)
- :mod:`harness.shading`      the seed's illumination model in float64 NumPy (the oracle) and its error model
- :mod:`harness.mitsuba`      scene model -> Mitsuba 3 scene with :mod:`harness.plugins` -> reference images;
                               :mod:`harness.environment` records versions, machine and the libLLVM in use
- :mod:`harness.raster`       scene model -> software rasterizer (flat / Gouraud / Phong)
- :mod:`harness.imageio`      EXR images with AOVs, sRGB PNG previews
- :mod:`harness.metrics`      image comparison: metrics, masks, error maps, thresholds

The Mitsuba plugins are the repository's ``plugins/`` folder, imported as :mod:`harness.plugins` (the link
``harness/plugins``; a wheel ships them there). The model, at the bottom, importable by them too:
:mod:`harness.registry` (specular models, shading methods, terms, integrator modes, masks and metrics: one
descriptor each; the spot cone's edge). Only the Mitsuba layer and the applications that load Mitsuba scenes
import the plugins.

The bundled scenes and the canonical references are the repository's ``scenes/`` and ``reference/``, found by
the leaf :mod:`harness.bundled` (links there in a checkout, package data in a wheel).

Shared leaves, importable from anywhere: :mod:`harness.vocabulary` (the harness's words, defined once),
:mod:`harness.errors` (errors and warnings a user can act on), :mod:`harness.jsonio` (the one JSON writer),
:mod:`harness.figures` (the one way to draw a PNG plot), :mod:`harness.text` (numbers in tables),
:mod:`harness.paths` (scene names as file names), :mod:`harness.interrupts` (Ctrl-C and SIGTERM),
:mod:`harness.atomic` (atomic file writes, for every writer), :mod:`harness.progress` (where the progress of long
reads deep in the libraries goes), :mod:`harness.threads` (numba stages run in chunks on threads),
:mod:`harness.kernel_cache` (numba's cached kernels dropped when a source they compile from changed).
"""

__version__ = "0.1.0"
