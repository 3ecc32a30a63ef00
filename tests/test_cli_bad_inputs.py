"""Bad input, table-driven: exit 2, exactly one line on stderr naming the file and key or the flag, no
traceback, and nothing written (no file, no folder).

Each row of :data:`ROWS` is (id, argv, fragment of the expected line). ``{in}`` in an argument is the folder
of prepared inputs (:func:`inputs`), ``{tmp}`` the test's own folder, which holds ``a_file`` (a regular file),
``folder.exr/`` and ``x.png/`` (folders named like files); the test compares both folders before and after.
Below the table, the cases that are not bad input but were reported with them.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from environment_support import require_llvm

from harness.cli import main
from harness.imageio import write_exr_image, write_png_preview

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
#: Small enough for milliseconds per render; every verb that gets this far renders nothing anyway.
WIDTH, HEIGHT = 16, 12
#: A place no file can be created in, whoever runs the tests: sysfs takes no new files.
READ_ONLY = "/sys/harness-test"
RENDERER = f"{sys.executable} {ROOT / 'examples' / 'numpy_renderer.py'} {{scene}} {{out}} --shading {{shading}}"


def _small(name: str, **replace) -> str:
    """The canonical scene ``name`` at WIDTH x HEIGHT, with ``key = value`` lines replaced."""
    text = (SCENES / f"{name}.toml").read_text()
    for key, value in {"width": WIDTH, "height": HEIGHT, **replace}.items():
        text, count = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert count == 1, f"{name}.toml: expected one line '{key} = …'"
    return text


def _mesh_scene(mesh_file: str) -> str:
    return f"""
[camera]
origin = [0.0, 0.0, 5.0]
target = [0.0, 0.0, 0.0]
fov = 35.0
width = {WIDTH}
height = {HEIGHT}
[materials.m]
kd = 0.5
[[objects]]
shape = "mesh"
material = "m"
file = "{mesh_file}"
"""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """Scenes, images and meshes that the rows read; nothing in it is written by a row."""
    d = tmp_path_factory.mktemp("inputs")
    (d / "scene.toml").write_text(_small("specular_sphere"))
    (d / "teapot.toml").write_text(_small("teapot"))
    (d / "ambient.toml").write_text(_small("ambient_sphere"))
    (d / "big.toml").write_text(_small("specular_sphere", width=16384, height=16384))
    (d / "fine_sphere.toml").write_text(_small("specular_sphere", tessellation=4096))
    (d / "narrow.toml").write_text(_small("specular_sphere", fov="1e-6"))
    (d / "fine_teapot.toml").write_text(_small("teapot", tessellation=4096))
    (d / "junk.obj").write_bytes(np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    write_png_preview(d / "image.obj", np.zeros((4, 4, 3)))
    (d / "huge.obj").write_text("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n")
    (d / "bowtie.obj").write_text("v 0 0 0\nv 1 1 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 4\n")
    for stem in ("junk", "image", "huge"):
        (d / f"{stem}_mesh.toml").write_text(_mesh_scene(f"{stem}.obj"))
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.2, 0.8, size=(HEIGHT, WIDTH, 3)).astype(np.float32)
    ids = np.zeros((HEIGHT, WIDTH), np.float32)
    ids[3:9, 4:12] = 1
    write_exr_image(d / "ref.exr", ref, {"object_id": ids})
    write_exr_image(d / "plain.exr", ref)
    write_exr_image(d / "test.exr", ref + 0.01)
    (d / "truncated.exr").write_bytes((d / "ref.exr").read_bytes()[:600])
    (d / "junk.npy").write_bytes(b"not an array at all, just text")
    with_nan = np.full((HEIGHT, WIDTH, 3), 0.5)
    with_nan[0, 0, 0] = np.nan
    np.save(d / "nan.npy", with_nan)
    for k in range(3):
        np.save(d / f"lit{k}.npy", np.full((HEIGHT, WIDTH, 3), 0.2 + 0.1 * k))
    return d


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.fixture(autouse=True)
def no_gpu(monkeypatch):
    """As on a machine without a GPU, whatever this one has (``cuda_*`` rows)."""
    from harness.mitsuba import variant

    monkeypatch.setenv("HARNESS_NO_CUDA", "1")
    variant._cuda_usable.cache_clear()
    yield
    variant._cuda_usable.cache_clear()


PHOTOMETRIC = ["inverse", "photometric", "{in}/lit0.npy", "{in}/lit1.npy", "{in}/lit2.npy", "--scene",
               "{in}/scene.toml"]
TO_LIGHTS = ["--to-light=0,0,1", "--to-light=1,0,1", "--to-light=0,1,1"]
VALIDATE = ["validate", "--cmd", RENDERER, "--scenes", "{in}/scene.toml", "--output-format", "npy"]

#: Verbs with a folder output: (name, argv without the output option, the option).
FOLDER_OUTPUTS = [
    ("refs-build", ["refs", "build", "{in}/scene.toml"], "--out"),
    ("export", ["export", "{in}/scene.toml"], "--out"),
    ("sweep", ["sweep", "{in}/scene.toml"], "--out"),
    ("artefacts", ["artefacts", "{in}/scene.toml"], "--out"),
    ("photometric", [*PHOTOMETRIC, *TO_LIGHTS], "--out"),
    ("fit", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/scene.toml"], "--out"),
    ("validate", VALIDATE, "--out"),
    ("validate-cache", [*VALIDATE, "--out", "{tmp}/v"], "--cache"),
    ("compare", ["compare", "{in}/ref.exr", "{in}/test.exr"], "--error-maps"),
    ("demo", ["demo"], "--out"),
]
#: Verbs with a file output.
FILE_OUTPUTS = [
    ("render", ["render", "{in}/scene.toml"], "--out", "x.exr"),
    ("validate-junit", [*VALIDATE, "--out", "{tmp}/v"], "--junit", "j.xml"),
]

#: Verbs with --size and --scale: (name, argv without them).
SIZED_VERBS = [
    ("render", ["render", "{in}/scene.toml", "--out", "{tmp}/a.exr"]),
    ("refs-build", ["refs", "build", "{in}/scene.toml", "--out", "{tmp}/r"]),
    ("artefacts", ["artefacts", "{in}/scene.toml", "--out", "{tmp}/a"]),
    ("demo", ["demo", "--out", "{tmp}/d"]),
]
#: Bad --size / --scale values for every verb of SIZED_VERBS: (id, options, fragment). The scenes are 16 x 12
#: (the canonical scenes, which the demo renders, 160 x 120): a factor of 2000 is beyond the width cap for both.
SIZE_AND_SCALE_ROWS = [
    ("size-and-scale", ["--size", "8x6", "--scale", "2"], "--scale: cannot be combined with --size"),
    ("size-0x0", ["--size", "0x0"], "--size: expected WIDTHxHEIGHT with positive integers"),
    ("size-beyond-the-cap", ["--size", "20000x4"], "--size: width must be <= 16384, got 20000"),
    ("scale-0", ["--scale", "0"], "--scale: must be > 0, got 0"),
    ("scale-negative", ["--scale", "-0.5"], "--scale: must be > 0, got -0.5"),
    ("scale-nan", ["--scale", "nan"], "--scale: must be a finite number, got nan"),
    ("scale-not-a-number", ["--scale", "half"], "--scale: expected a number, got 'half'"),
    ("scale-beyond-the-cap", ["--scale", "2000"], "--scale 2000: width must be <= 16384, got "),
]

ROWS = [
    # -- --size and --scale on the verbs that render scenes
    *[(f"{verb}-{name}", [*argv, *options], fragment) for verb, argv in SIZED_VERBS
      for name, options, fragment in SIZE_AND_SCALE_ROWS],
    # -- sizes and counts the renderers cannot meet (C2, C3, C14)
    ("validate-size-20000x4", [*VALIDATE, "--size", "20000x4", "--out", "{tmp}/v"],
     "--size: width must be <= 16384, got 20000"),
    ("render-16384-square", ["render", "{in}/big.toml", "--out", "{tmp}/a.exr"],
     "big.toml: camera.height: 16384 x 16384 = 268435456 pixels; at most 16777216"),
    # -- pixels narrower than float32 can aim a ray at: refused for both backends
    *[(f"render-{backend}-fov-1e-6", ["render", "{in}/narrow.toml", "--backend", backend, "--out", "{tmp}/a.exr"],
       "narrow.toml: camera.fov: must be >= 0.00227 degrees at width 16, got 1e-06")
      for backend in ("mitsuba", "raster")],
    ("render-sphere-tessellation-4096", ["render", "{in}/fine_sphere.toml", "--out", "{tmp}/a.exr"],
     "fine_sphere.toml: objects[0].tessellation: 4096 makes 16769024 triangles of this sphere"),
    ("render-teapot-tessellation-4096", ["render", "{in}/fine_teapot.toml", "--out", "{tmp}/a.exr"],
     "fine_teapot.toml: objects[0].tessellation: 4096 makes 1073709056 triangles of this teapot"),
    ("export-size-100000-square", ["export", "{in}/scene.toml", "--size", "100000x100000", "--out", "{tmp}/e"],
     "--size: width must be <= 16384, got 100000"),
    ("export-size-over-the-pixel-cap", ["export", "{in}/scene.toml", "--size", "8192x8192", "--out", "{tmp}/e"],
     "--size: 8192 x 8192 = 67108864 pixels; at most 16777216"),
    ("bench-plans-size-0x0", ["bench", "plans", "{in}/scene.toml", "--size", "0x0"],
     "--size: expected WIDTHxHEIGHT with positive integers"),
    ("bench-raster-triangles-1e9", ["bench", "raster", "--triangles", "1e9"], "--triangles: must be <= 4000000"),
    ("bench-raster-triangles-1.5", ["bench", "raster", "--triangles", "1.5"], "--triangles: expected an integer"),
    # -- option values (C7)
    ("render-spp-0", ["render", "{in}/scene.toml", "--spp", "0", "--out", "{tmp}/a.exr"],
     "--spp: must be >= 1, got 0"),
    ("render-spp-negative", ["render", "{in}/scene.toml", "--spp", "-3", "--out", "{tmp}/a.exr"],
     "--spp: must be >= 1, got -3"),
    ("render-spp-4-phong", ["render", "{in}/scene.toml", "--spp", "4", "--out", "{tmp}/a.exr"],
     "--spp: --mode direct takes one deterministic sample at each pixel centre, got 4"),
    ("render-ssaa-0", ["render", "{in}/scene.toml", "--backend", "raster", "--ssaa", "0", "--out", "{tmp}/a.exr"],
     "--ssaa: must be >= 1, got 0"),
    ("render-ssaa-negative", ["render", "{in}/scene.toml", "--backend", "raster", "--ssaa", "-2", "--out",
                              "{tmp}/a.exr"], "--ssaa: must be >= 1, got -2"),
    ("render-ssaa-17", ["render", "{in}/scene.toml", "--backend", "raster", "--ssaa", "17", "--out", "{tmp}/a.exr"],
     "--ssaa: must be <= 16, got 17"),
    ("refs-build-attempts-0", ["refs", "build", "{in}/scene.toml", "--attempts", "0", "--out", "{tmp}/r"],
     "--attempts: must be >= 1, got 0"),
    ("refs-build-spp-0", ["refs", "build", "{in}/scene.toml", "--spp", "0", "--out", "{tmp}/r"],
     "--spp: must be >= 1, got 0"),
    ("refs-build-spp-2-phong", ["refs", "build", "{in}/scene.toml", "--spp", "2", "--out", "{tmp}/r"],
     "--spp: --mode direct takes one deterministic sample"),
    ("render-spectral", ["render", "{in}/scene.toml", "--variant", "llvm_ad_spectral", "--out", "{tmp}/a.exr"],
     "--variant llvm_ad_spectral: the harness renders RGB or mono"),
    ("render-polarized", ["render", "{in}/scene.toml", "--variant", "scalar_spectral_polarized", "--out",
                          "{tmp}/a.exr"], "--variant scalar_spectral_polarized: the harness renders RGB or mono"),
    ("refs-build-spectral", ["refs", "build", "{in}/scene.toml", "--variant", "llvm_ad_spectral", "--out",
                             "{tmp}/r"], "--variant llvm_ad_spectral: the harness renders RGB or mono"),
    ("bench-mitsuba-spectral", ["bench", "mitsuba", "--variant", "llvm_ad_spectral"],
     "--variant llvm_ad_spectral: the harness renders RGB or mono"),
    ("render-unknown-variant", ["render", "{in}/scene.toml", "--variant", "bogus", "--out", "{tmp}/a.exr"],
     "--variant: unknown Mitsuba variant 'bogus'"),
    ("doctor-cuda-without-gpu", ["doctor", "--variant", "cuda_ad_rgb"],
     "--variant cuda_ad_rgb: no usable CUDA GPU here"),
    ("render-cuda-without-gpu", ["render", "{in}/scene.toml", "--variant", "cuda_ad_rgb", "--out", "{tmp}/a.exr"],
     "--variant cuda_ad_rgb: no usable CUDA GPU here"),
    ("fit-cuda-without-gpu", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/scene.toml", "--variant",
                              "cuda_ad_rgb", "--out", "{tmp}/f"], "--variant cuda_ad_rgb: no usable CUDA GPU here"),
    ("fit-non-ad-variant", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/scene.toml", "--variant",
                            "scalar_rgb", "--out", "{tmp}/f"], "--variant scalar_rgb: fitting differentiates"),
    ("bench-mitsuba-size-0", ["bench", "mitsuba", "--size", "0"], "--size: must be >= 1, got 0"),
    ("bench-mitsuba-size-negative", ["bench", "mitsuba", "--size", "-5"], "--size: must be >= 1, got -5"),
    ("bench-mitsuba-repeats-0", ["bench", "mitsuba", "--repeats", "0"], "--repeats: must be >= 1, got 0"),
    ("bench-raster-repeats-0", ["bench", "raster", "--repeats", "0"], "--repeats: must be >= 1, got 0"),
    ("bench-plans-repeats-0", ["bench", "plans", "--repeats", "0"], "--repeats: must be >= 1, got 0"),
    ("bench-refs-workers-0", ["bench", "refs", "--workers", "0"], "--workers: each count must be >= 1, got 0"),
    ("bench-refs-repeat-0", ["bench", "refs", "--repeat", "0"], "--repeat: must be >= 1, got 0"),
    ("bench-startup-repeats-0", ["bench", "startup", "--repeats", "0"], "--repeats: must be >= 1, got 0"),
    ("bench-startup-only-unknown", ["bench", "startup", "--only", "bogus"],
     "--only bogus: expected some of help, plan"),
    ("bench-refs-workers-with-scheduler", ["bench", "refs", "{in}/scene.toml", "--executor", "dask", "--scheduler",
                                           "tcp://127.0.0.1:1", "--workers", "2"],
     "--workers: a dask scheduler's cluster has the workers it was started with"),
    ("bench-refs-scheduler-not-an-address", ["bench", "refs", "{in}/scene.toml", "--executor", "dask",
                                             "--scheduler", "nonsense"],
     "--scheduler nonsense: cannot reach a dask scheduler there (missing port number"),
    ("refs-build-scheduler-not-an-address", ["refs", "build", "{in}/scene.toml", "--executor", "dask", "--scheduler",
                                             "nonsense", "--out", "{tmp}/r"],
     "--scheduler nonsense: cannot reach a dask scheduler there (missing port number"),
    # -- an option of one value given twice: either could be the one meant
    ("refs-build-workers-twice", ["refs", "build", "{in}/scene.toml", "--workers", "1", "--workers", "2", "--out",
                                  "{tmp}/r"], "--workers: given twice (1, 2)"),
    ("refs-build-out-twice", ["refs", "build", "{in}/scene.toml", "--out", "{tmp}/r", "--out", "{tmp}/s"],
     "--out: given twice ({tmp}/r, {tmp}/s)"),
    ("bench-refs-workers-twice", ["bench", "refs", "--workers", "1", "--workers", "2"],
     "--workers: given twice (1, 2)"),
    ("render-size-twice", ["render", "{in}/scene.toml", "--size", "8x6", "--size=4x3", "--out", "{tmp}/a.exr"],
     "--size: given twice (8x6, 4x3)"),
    ("artefacts-orientations-0", ["artefacts", "{in}/scene.toml", "--orientations", "0", "--out", "{tmp}/a"],
     "--orientations: must be >= 1, got 0"),
    ("artefacts-exponent-underflows", ["artefacts", "{in}/scene.toml", "--exponent", "1e30", "--tessellation", "8",
                                       "--orientations", "1", "--no-study", "--json", "--out", "{tmp}/a"],
     "--exponent: 1e+30: the highlight underflows to 0 at every pixel of the reference"),
    ("artefacts-orientations-without-end", ["artefacts", "{in}/scene.toml", "--orientations", "1000000", "--out",
                                            "{tmp}/a"], "--orientations: must be <= 1024, got 1000000"),
    ("fit-negative-init", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/scene.toml", "--params", "kd,n",
                           "--init", "kd=-1", "--out", "{tmp}/f"],
     "--init kd: expected a number or 3 numbers, finite and >= 0, got -1.0"),
    ("fit-init-n-not-positive", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/scene.toml", "--params",
                                 "kd,n", "--init", "n=0", "--out", "{tmp}/f"],
     "--init n: the exponent is fitted as log n and must start > 0, got 0.0"),
    ("fit-params-trailing-comma", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/scene.toml", "--params",
                                   "kd,", "--out", "{tmp}/f"], "--params: an empty name in 'kd,'"),
    ("photometric-to-light-count", [*PHOTOMETRIC, *TO_LIGHTS[:2], "--out", "{tmp}/p"],
     "--to-light: given 2 times for 3 images; give one direction per image"),
    ("photometric-irradiance-without-to-light", [*PHOTOMETRIC, "--irradiance", "2", "--out", "{tmp}/p"],
     "--irradiance: only with --to-light"),
    ("validate-timeout-nan", [*VALIDATE, "--timeout", "nan", "--out", "{tmp}/v"],
     "--timeout: must be a finite number, got nan"),
    ("validate-output-range-reversed", [*VALIDATE, "--output-range", "1,0", "--out", "{tmp}/v"],
     "--output-range: must be two finite numbers LO < HI, got 1,0"),
    ("validate-output-range-not-numbers", [*VALIDATE, "--output-range", "low,high", "--out", "{tmp}/v"],
     "--output-range: must be LO,HI (two numbers), got 'low,high'"),
    ("validate-bits-0", [*VALIDATE, "--bits", "0", "--out", "{tmp}/v"],
     "--bits: must be an integer from 1 to 32, got 0"),
    ("sweep-repeats-0", ["sweep", "{in}/scene.toml", "--repeats", "0", "--out", "{tmp}/s"],
     "--repeats: must be >= 1, got 0"),
    # -- partial output (C9): checked before anything is written
    ("render-png-preview-is-a-folder", ["render", "{in}/scene.toml", "--out", "{tmp}/x.exr"],
     "x.png is a folder"),
    ("render-energy-error", ["render", "{in}/teapot.toml", "--mode", "path", "--energy", "error", "--out",
                             "{tmp}/a.exr"],
     "teapot.toml: materials.porcelain: kd + ks = 1.25 > 1 in channel R; path mode's normalized BSDF needs <= 1 "
     "(--energy scale divides kd and ks by 1.25)"),
    ("refs-build-energy-error", ["refs", "build", "{in}/teapot.toml", "--mode", "path", "--energy", "error",
                                 "--out", "{tmp}/r"], "teapot.toml: materials.porcelain: kd + ks = 1.25 > 1"),
    ("render-energy-in-direct-mode", ["render", "{in}/teapot.toml", "--energy", "error", "--out", "{tmp}/a.exr"],
     "--energy: applies to --mode path only"),
    ("refs-build-bad-scene", ["refs", "build", "{in}/scene.toml", "{in}/fine_sphere.toml", "--out", "{tmp}/r"],
     "fine_sphere.toml: objects[0].tessellation"),
    # -- thresholds that cannot fail, or fail for the wrong reason (C10, C14)
    ("compare-nan-threshold", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above", "rmse=nan"],
     "--fail-above: 'rmse=nan': the limit must be a finite number"),
    ("compare-inf-threshold", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above", "rmse=inf"],
     "--fail-above: 'rmse=inf': the limit must be a finite number"),
    ("compare-negative-error-threshold", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above", "rmse=-1"],
     "--fail-above: 'rmse=-1': can never pass, rmse is at least 0"),
    ("compare-ssim-above-1", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above", "ssim=1.5"],
     "--fail-above: 'ssim=1.5': can never pass, ssim is at most 1"),
    ("sweep-nan-budget", ["sweep", "{in}/scene.toml", "--budget", "rmse=nan", "--out", "{tmp}/s"],
     "--budget: 'rmse=nan': the limit must be a finite number"),
    ("validate-nan-threshold", [*VALIDATE, "--fail-above", "rmse=nan", "--out", "{tmp}/v"],
     "--fail-above: 'rmse=nan': the limit must be a finite number"),
    ("compare-unknown-mask-in-threshold", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above",
                                           "rmse@bogus=0.1"], "--fail-above: 'rmse@bogus=0.1': unknown mask 'bogus'"),
    ("compare-threshold-mask-not-in-reference", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above",
                                                 "rmse@highlight=0.1"],
     "--fail-above: 'highlight' not available from"),
    ("compare-mask-with-no-masks-available", ["compare", "{in}/plain.exr", "{in}/test.exr", "--mask", "covered"],
     "plain.exr; available: all\n"),  # and nothing after "all"
    ("compare-z-test", ["compare", "{in}/ref.exr", "{in}/test.exr", "--metric", "z_test"],
     "--metric: unknown metric 'z_test' (it needs per-pixel variances"),
    ("compare-z-test-threshold", ["compare", "{in}/ref.exr", "{in}/test.exr", "--fail-above", "z_test=1"],
     "--fail-above: unknown metric 'z_test'"),
    # -- inverse photometric and fit (C11)
    ("photometric-zero-direction", [*PHOTOMETRIC, "--to-light=0,0,0", *TO_LIGHTS[1:], "--out", "{tmp}/p"],
     "--to-light: 0,0,0 is the zero vector"),
    ("photometric-nan-direction", [*PHOTOMETRIC, "--to-light=nan,0,1", *TO_LIGHTS[1:], "--out", "{tmp}/p"],
     "--to-light: nan,0,1: every number must be finite"),
    ("photometric-negative-ambient", [*PHOTOMETRIC, *TO_LIGHTS, "--ambient", "-1", "--out", "{tmp}/p"],
     "--ambient: must be a finite number >= 0"),
    ("photometric-negative-irradiance", [*PHOTOMETRIC, *TO_LIGHTS, "--irradiance", "-1", "--out", "{tmp}/p"],
     "--irradiance: must be > 0, got -1"),
    ("photometric-estimate-with-3-images", [*PHOTOMETRIC, *TO_LIGHTS, "--ambient", "estimate", "--out", "{tmp}/p"],
     "--ambient estimate: needs at least 4 images"),
    ("fit-kd-without-light", ["inverse", "fit", "{in}/test.exr", "--scene", "{in}/ambient.toml", "--params", "kd",
                              "--out", "{tmp}/f"], "params: kd cannot change the images"),
    # -- options of the other backend (C12)
    ("render-shading-on-mitsuba", ["render", "{in}/scene.toml", "--shading", "flat", "--out", "{tmp}/a.exr"],
     "--shading: a raster option; it does not apply to --backend mitsuba"),
    ("render-raster-with-variant", ["render", "{in}/scene.toml", "--backend", "raster", "--variant", "bogus",
                                    "--out", "{tmp}/a.exr"],
     "--variant: a mitsuba option; it does not apply to --backend raster"),
    ("render-raster-with-path-mode", ["render", "{in}/scene.toml", "--backend", "raster", "--mode", "path", "--out",
                                      "{tmp}/a.exr"], "--mode: a mitsuba option"),
    ("render-raster-with-spp", ["render", "{in}/scene.toml", "--backend", "raster", "--spp", "64", "--out",
                                "{tmp}/a.exr"], "--spp: a mitsuba option"),
    # -- messages (C13)
    ("compare-truncated-exr", ["compare", "{in}/ref.exr", "{in}/truncated.exr"],
     "truncated.exr: cannot read as OpenEXR ("),
    ("compare-garbage-npy", ["compare", "{in}/ref.exr", "{in}/junk.npy"],
     "junk.npy: cannot read as .npy (not a NumPy .npy file"),
    ("compare-nan-test", ["compare", "{in}/ref.exr", "{in}/nan.npy"], "nan.npy: has NaN or infinite values in 1 "
                                                                      "pixels"),
    ("compare-nan-reference", ["compare", "{in}/nan.npy", "{in}/ref.exr"], "nan.npy: has NaN or infinite values"),
    ("render-binary-junk-obj", ["render", "{in}/junk_mesh.toml", "--out", "{tmp}/a.exr"],
     "junk.obj: cannot load mesh (objects[0].file): it is not a text OBJ file"),
    ("render-png-named-obj", ["render", "{in}/image_mesh.toml", "--out", "{tmp}/a.exr"],
     "image.obj: cannot load mesh (objects[0].file): it is a PNG image, not a mesh"),
    ("import-face-crossing-itself", ["import", "{in}/bowtie.obj", "--out", "{tmp}/s.toml"],
     "bowtie.obj:5: f: the polygon crosses itself (its edge from corner 1 to 2 crosses the edge from corner 3 to 4)"),
    ("render-vertex-beyond-float32", ["render", "{in}/huge_mesh.toml", "--out", "{tmp}/a.exr"],
     "huge.obj: vertex 1 has x = 1e+39, beyond the float32 range"),
    # -- unwritable outputs (C8)
    *[(f"{name}-read-only-out", [*argv, option, f"{READ_ONLY}/out"], f"{option}: cannot write {READ_ONLY}/out")
      for name, argv, option in FOLDER_OUTPUTS],
    *[(f"{name}-out-under-a-file", [*argv, option, "{tmp}/a_file/out"], "a_file is a file, not a folder")
      for name, argv, option in FOLDER_OUTPUTS],
    *[(f"{name}-out-is-a-file", [*argv, option, "{tmp}/a_file"], f"{option}: {{tmp}}/a_file is a file, not a folder")
      for name, argv, option in FOLDER_OUTPUTS],
    *[(f"{name}-read-only-out", [*argv, option, f"{READ_ONLY}/{file}"], f"{option}: cannot write {READ_ONLY}/{file}")
      for name, argv, option, file in FILE_OUTPUTS],
    *[(f"{name}-out-under-a-file", [*argv, option, f"{{tmp}}/a_file/{file}"], "a_file is a file, not a folder")
      for name, argv, option, file in FILE_OUTPUTS],
    *[(f"{name}-out-is-a-folder", [*argv, option, "{tmp}/folder.exr"], "folder.exr is a folder")
      for name, argv, option, _ in FILE_OUTPUTS],
]


@pytest.mark.parametrize(("argv", "fragment"), [row[1:] for row in ROWS], ids=[row[0] for row in ROWS])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(inputs, tmp_path, monkeypatch, capsys, argv, fragment):
    monkeypatch.chdir(tmp_path)  # a default output folder (validate's cache) would land here
    (tmp_path / "a_file").write_text("a file where a folder is needed\n")
    (tmp_path / "folder.exr").mkdir()
    (tmp_path / "x.png").mkdir()
    before, inputs_before = _tree(tmp_path), _tree(inputs)
    places = {"in": str(inputs), "tmp": str(tmp_path)}
    code = main([arg.format(**places) if arg != RENDERER else arg for arg in argv])
    out, err = capsys.readouterr()
    assert code == 2, f"exit {code}\n{err}"
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.endswith("\n"), f"not one line:\n{err}"
    assert fragment.format(**places) in err
    assert _tree(tmp_path) == before and _tree(inputs) == inputs_before


def test_row_ids_are_unique():
    ids = [row[0] for row in ROWS]
    assert len(ids) == len(set(ids))


# -- reported with the bad inputs, but not bad input ----------------------------------------------------------

def test_options_meant_to_repeat_keep_every_value_and_the_namespace_no_bookkeeping():
    from harness.cli import build_parser

    args = build_parser().parse_args(["validate", "--cmd", "r", "--shading", "flat", "--shading", "phong",
                                      "--fail-above", "rmse=0.1", "--fail-above", "ssim=0.5"])
    assert args.shading == ["flat", "phong"] and args.fail_above == ["rmse=0.1", "ssim=0.5"]
    assert not [name for name in vars(args) if name.startswith("_")]


def test_scene_with_a_byte_order_mark_loads_as_without(tmp_path):
    from harness.scene import load_scene

    text = _small("specular_sphere")
    plain, bom = tmp_path / "plain" / "scene.toml", tmp_path / "bom" / "scene.toml"
    for path, encoding in ((plain, "utf-8"), (bom, "utf-8-sig")):
        path.parent.mkdir()
        path.write_text(text, encoding=encoding)
    assert bom.read_bytes().startswith(b"\xef\xbb\xbf")
    assert load_scene(bom).to_dict() == load_scene(plain).to_dict()


def test_interrupted_reference_set_fails_verify_listing_its_items(tmp_path, capsys):
    items = tmp_path / "set" / ".items"
    items.mkdir(parents=True)
    for key in ("teapot", "teapot@mesh"):
        (items / f"{key}.json").write_text("{}")
    assert main(["refs", "verify", str(tmp_path / "set"), "--json"]) == 1
    problems = json.loads(capsys.readouterr().out)["problems"]
    assert [(p["file"], p["kind"]) for p in problems] == [("manifest.json", "missing")]
    assert "interrupted" in problems[0]["detail"] and "teapot, teapot@mesh" in problems[0]["detail"]


def test_verify_counts_one_problem_in_the_singular(inputs, tmp_path, capsys):
    out = tmp_path / "set"
    assert main(["refs", "build", str(inputs / "scene.toml"), "--geometry", "analytic", "--out", str(out)]) == 0
    (out / "scene.png").unlink()
    capsys.readouterr()
    assert main(["refs", "verify", str(out)]) == 1
    printed = "".join(capsys.readouterr().out.split())  # the table's title may wrap
    assert f"{out}:1problem" in printed and "1problems" not in printed


def test_mono_variant_warns_in_one_line_that_colours_turn_grey(inputs, tmp_path, capsys):
    require_llvm()
    assert main(["render", str(inputs / "scene.toml"), "--variant", "llvm_ad_mono", "--out",
                 str(tmp_path / "a.exr")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--variant llvm_ad_mono renders one luminance channel" in err and "come out grey" in err
    assert "materials.plastic.ka = [0.2, 0.3, 0.9]" in err


def test_error_maps_of_a_16384x8_image_are_bounded_pngs_and_full_size_exrs(tmp_path, capsys):
    from PIL import Image

    from harness.imageio import read_exr
    from harness.metrics.error_maps import FIGURE_DPI, FIGURE_MAP_HEIGHT_IN, FIGURE_MAX_WIDTH_IN

    rng = np.random.default_rng(2)
    ref = rng.uniform(0.2, 0.8, size=(8, 16384, 3)).astype(np.float32)
    write_exr_image(tmp_path / "ref.exr", ref)
    write_exr_image(tmp_path / "test.exr", ref * 1.01)
    maps = tmp_path / "maps"
    assert main(["compare", str(tmp_path / "ref.exr"), str(tmp_path / "test.exr"), "--metric", "rmse",
                 "--error-maps", str(maps)]) == 0
    capsys.readouterr()
    largest = (FIGURE_DPI * FIGURE_MAX_WIDTH_IN, FIGURE_DPI * (FIGURE_MAP_HEIGHT_IN + 1))
    for png in maps.glob("*.png"):
        width, height = Image.open(png).size
        assert width <= largest[0] and height <= largest[1], png.name
    for exr in maps.glob("*.exr"):
        assert read_exr(exr)["Y"].shape == (8, 16384)


def test_sweep_writes_inside_out_whatever_the_scene_name(tmp_path, capsys):
    """A scene named ``../escaped`` (or an absolute path) is written in a folder of ``--out``."""
    scene = tmp_path / "scene.toml"
    scene.write_text('name = "../escaped"\n' + _small("diffuse_sphere", width=4, height=3))
    out = tmp_path / "deep" / "out"
    assert main(["sweep", str(scene), "--out", str(out), "--repeats", "1", "--json"]) == 0
    capsys.readouterr()
    assert {p.name for p in tmp_path.iterdir()} == {"scene.toml", "deep"}
    assert {p.name for p in (tmp_path / "deep").iterdir()} == {"out"}
    assert (out / "_._escaped" / "pareto.png").is_file()


@pytest.mark.parametrize(("name", "safe"), [("../x", "_._x"), ("/abs/path", "_abs_path"), (".hidden", "_hidden"),
                                            ("..", "_."), ("", "_"), ("plain-name_1.0", "plain-name_1.0")])
def test_safe_name_is_one_visible_path_component(name, safe):
    from harness.paths import safe_name

    assert safe_name(name) == safe


@pytest.mark.parametrize("backend", ["mitsuba", "raster"])
@pytest.mark.parametrize("failing", ["write_exr_image", "write_png_preview"])
def test_running_out_of_memory_is_one_line_exit_2_and_leaves_no_half_output(inputs, tmp_path, monkeypatch, capsys,
                                                                            backend, failing):
    """A 4096² render within the caps ran out of memory on a small machine with a traceback: now one line that
    says what to make smaller, and neither the EXR nor its preview without the other."""
    import harness.imageio

    def out_of_memory(*args, **kwargs):
        raise MemoryError("Unable to allocate 2.50 GiB for an array with shape (4096, 4096, 20)")

    monkeypatch.setattr(harness.imageio, failing, out_of_memory)
    code = main(["render", str(inputs / "ambient.toml"), "--backend", backend, "--out", str(tmp_path / "a.exr")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("harness: out of memory (Unable to allocate 2.50 GiB") and "smaller --size" in err
    assert not (tmp_path / "a.exr").exists() and not (tmp_path / "a.png").exists()


def test_a_one_call_mitsuba_render_holds_its_film_once_in_float32(inputs):
    """What bounds Mitsuba's peak memory at 4096²: the film as rendered (float32, 20 channels) is the only
    copy; the RGB and every AOV are views of it (a float64 copy and per-AOV copies were 2.5 GiB and 1.25 GiB
    more)."""
    require_llvm()
    from harness.mitsuba import render as mitsuba_render
    from harness.scene import load_scene

    arrays = []
    keep = mitsuba_render.render_array

    def recorded(*args, **kwargs):
        arrays.append(keep(*args, **kwargs))
        return arrays[-1]

    import unittest.mock

    with unittest.mock.patch.object(mitsuba_render, "render_array", recorded):
        result = mitsuba_render.render_scene(load_scene(inputs / "ambient.toml"))
    (film,) = arrays
    assert film.dtype == np.float32 and film.shape == (HEIGHT, WIDTH, 20)
    views = [result.rgb, *(v for k, v in result.aovs.items() if k not in ("object_id", "depth"))]
    assert all(np.shares_memory(view, film) for view in views)
