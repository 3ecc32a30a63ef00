"""The ``harness`` command line: ``harness VERB [NOUN] …``.

Exit status: 0 = ok, 1 = a threshold or a check failed, 2 = bad input or usage, 130 = interrupted (Ctrl-C),
143 = terminated (SIGTERM, handled like Ctrl-C: worker processes stopped, temporaries removed; see
:mod:`harness.interrupts`). User mistakes are printed as one line on stderr, without a traceback, and so is
an interrupt ("harness: interrupted", "harness: terminated"). ``--json`` prints machine-readable output on
stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from harness.errors import UserError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints the usage block otherwise)
        raise UserError(f"{self.prog}: {message}")


#: Modules that add their own verbs: each has ``add_commands(subparsers, parser_class)``, whose handlers
#: take the parsed ``args`` and return an exit status. Helpers shared with them: :func:`print_json`,
#: :func:`table`, :class:`harness.errors.UserError`, ``EXIT_*``.
COMMAND_MODULES: tuple[str, ...] = ("harness.sweep.cli", "harness.plan", "harness.export", "harness.validate",
                                   "harness.stability.cli", "harness.inverse.cli")


def _print_json(data) -> None:
    json.dump(data, sys.stdout, indent=2, sort_keys=True, default=str)
    sys.stdout.write("\n")


def _table(title: str, columns: list[str], rows: list[list]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for c in columns:
        table.add_column(c)
    for r in rows:
        table.add_row(*[str(x) for x in r])
    # Not a terminal (a pipe, a CI log): no width to fit, so don't truncate the numbers to 80 columns.
    Console(width=None if sys.stdout.isatty() else 200).print(table)


# -- doctor ---------------------------------------------------------------------------------------------------

def cmd_doctor(args) -> int:
    import platform

    from harness.mitsuba.variant import candidate_llvm_paths, configure_llvm, select_variant

    llvm = configure_llvm()
    variant = select_variant(args.variant)
    import drjit
    import mitsuba
    import numpy

    from harness import __version__

    info = {
        "variant": variant,
        "llvm_path": llvm.path,
        "llvm_source": llvm.source,
        "llvm_usable": llvm.usable,
        "llvm_candidates": [p for p, _ in candidate_llvm_paths()],
        "versions": {"harness": __version__, "mitsuba": mitsuba.__version__, "drjit": drjit.__version__,
                     "numpy": numpy.__version__, "python": platform.python_version()},
        "variants": mitsuba.variants(),
        "cpu": platform.processor() or platform.machine(),
    }
    try:
        import numba

        info["versions"]["numba"] = numba.__version__
    except ImportError:
        pass
    if args.json:
        _print_json(info)
    else:
        rows = [["variant", variant], ["LLVM", f"{llvm.path} ({llvm.source}, usable={llvm.usable})"]]
        rows += [[k, v] for k, v in info["versions"].items()]
        _table("harness doctor", ["what", "value"], rows)
    return EXIT_OK


# -- render ---------------------------------------------------------------------------------------------------

def _write_render(out: Path, rgb, aovs, metadata: dict) -> None:
    from harness.imageio import write_exr_image, write_png_preview

    out.parent.mkdir(parents=True, exist_ok=True)
    write_exr_image(out, rgb, aovs, metadata={k: str(v) for k, v in metadata.items()})
    write_png_preview(out.with_suffix(".png"), rgb)


def cmd_render(args) -> int:
    from harness.scene import load_scene

    if Path(args.out).suffix.lower() != ".exr":
        raise UserError(f"--out: must end in .exr, got {args.out}")
    scene = load_scene(args.scene)  # validates before anything is written
    if args.backend == "mitsuba":
        from harness.mitsuba.render import render_scene

        result = render_scene(scene, geometry=args.geometry, mode=args.mode, spp=args.spp, variant=args.variant)
        meta = {"backend": "mitsuba", "variant": result.variant, "render_s": f"{result.render_s:.6f}",
                **result.params}
        rgb, aovs, seconds = result.rgb, result.aovs, result.render_s
    else:
        from harness.raster import render

        result = render(scene, shading=args.shading, interp=args.interp, ssaa=args.ssaa, dtype=args.dtype)
        seconds = sum(result.timings.values()) if getattr(result, "timings", None) else float("nan")
        meta = {"backend": "raster", "shading": args.shading, "interp": args.interp, "ssaa": args.ssaa,
                "dtype": args.dtype, "render_s": f"{seconds:.6f}"}
        rgb, aovs = result.rgb, result.aovs
    meta["scene_hash"] = scene.content_hash()
    _write_render(Path(args.out), rgb, aovs, meta)
    if args.json:
        _print_json({"out": args.out, "preview": str(Path(args.out).with_suffix(".png")), **meta})
    else:
        print(f"wrote {args.out} and {Path(args.out).with_suffix('.png')} ({seconds * 1e3:.1f} ms)")
    return EXIT_OK


# -- refs -----------------------------------------------------------------------------------------------------

CANONICAL_SCENES = ("ambient_sphere", "diffuse_sphere", "specular_sphere", "teapot", "spot_floor",
                    "lowpoly_sphere", "mach_cylinder", "directional_scene")


def canonical_scene_paths() -> list[Path]:
    root = Path(__file__).resolve().parent.parent / "scenes"
    return [root / f"{name}.toml" for name in CANONICAL_SCENES]


def _scene_args(paths: list[str]) -> list[str]:
    if paths:
        for p in paths:
            if not Path(p).is_file():
                raise UserError(f"{p}: no such scene file")
        return paths
    return [str(p.relative_to(Path.cwd())) if p.is_relative_to(Path.cwd()) else str(p)
            for p in canonical_scene_paths()]


def cmd_refs_build(args) -> int:
    from rich.progress import Progress

    from harness import refs
    from harness.executors import WorkerLostError
    from harness.scene import load_scene

    scenes = _scene_args(args.scenes)
    for s in scenes:
        load_scene(s)  # every scene valid before the first render
    geometries = ("analytic", "mesh") if args.geometry == "both" else (args.geometry,)
    items = refs.plan(scenes, geometries=geometries, mode=args.mode, spp=args.spp)
    with Progress(disable=args.json or not sys.stderr.isatty(), transient=True) as bar:
        task = bar.add_task("rendering references", total=len(items))

        def progress(event, item, record):
            bar.advance(task)
            if not args.json:
                what = "kept" if event == "skip" else f"rendered in {record['render_s']:.2f} s"
                bar.console.print(f"{item.key}: {what}")

        try:
            manifest = refs.build(items, args.out, variant=args.variant, workers=args.workers,
                                  executor=args.executor, scheduler=args.scheduler, progress=progress,
                                  attempts=args.attempts)
        except WorkerLostError as exc:
            print(f"harness refs build: {exc}", file=sys.stderr)
            return EXIT_FAILED
    if args.json:
        _print_json({"out": args.out, "items": sorted(manifest["items"])})
    else:
        print(f"reference set {args.out}: {len(manifest['items'])} items, manifest {Path(args.out) / refs.MANIFEST}")
    return EXIT_OK


def cmd_refs_verify(args) -> int:
    from harness import refs

    manifest, problems = refs.verify(args.set, render=args.render)
    ok = not problems
    if args.json:
        _print_json({"ok": ok, "items": len(manifest.get("items", {})),
                     "problems": [vars(p) for p in problems]})
    elif ok:
        also = ", and each renders the same today" if args.render else ""
        print(f"{args.set}: {len(manifest['items'])} items, every file present and unchanged{also}")
    else:
        _table(f"{args.set}: {len(problems)} problems", ["file", "problem", "detail"],
               [[p.file, p.kind, p.detail] for p in problems])
    return EXIT_OK if ok else EXIT_FAILED


# -- compare --------------------------------------------------------------------------------------------------

def parse_thresholds(items: list[str]) -> list[tuple[str, str, float]]:
    """``METRIC=VALUE`` or ``METRIC@MASK=VALUE`` -> (metric, mask, value); the mask defaults to ``all``."""
    from harness.metrics import METRICS

    out = []
    for item in items:
        key, sep, value = item.partition("=")
        metric, _, mask = key.partition("@")
        if not sep or not metric:
            raise UserError(f"--fail-above: expected METRIC=VALUE or METRIC@MASK=VALUE, got {item!r}")
        if metric not in METRICS:
            raise UserError(f"--fail-above: unknown metric {metric!r}; allowed: {', '.join(METRICS)}")
        try:
            limit = float(value)
        except ValueError:
            raise UserError(f"--fail-above: {item!r}: {value!r} is not a number") from None
        out.append((metric, mask or "all", limit))
    return out


#: Metrics where larger is better: a threshold on them fails when the value is *below* it.
HIGHER_IS_BETTER = frozenset({"psnr", "ssim"})


def check_thresholds(report: dict, thresholds) -> list[str]:
    failures = []
    for metric, mask, limit in thresholds:
        value = report.get(mask, {}).get(metric)
        if value is None:
            failures.append(f"{metric}@{mask}: no value (mask absent or empty)")
        elif (value < limit) if metric in HIGHER_IS_BETTER else (value > limit):
            word = "below" if metric in HIGHER_IS_BETTER else "above"
            failures.append(f"{metric}@{mask} = {value:.6g} is {word} the threshold {limit:g}")
    return failures


def cmd_compare(args) -> int:
    from harness.imageio import read_image
    from harness.metrics import DEFAULT_METRICS, METRICS, compare, standard_masks, write_error_maps

    thresholds = parse_thresholds(args.fail_above)
    metrics = list(dict.fromkeys(args.metric or list(DEFAULT_METRICS) + [t[0] for t in thresholds]))
    for name in metrics:
        if name not in METRICS:
            raise UserError(f"--metric: unknown metric {name!r}; allowed: {', '.join(METRICS)}")
    for path in (args.ref, args.test):
        if not Path(path).is_file():
            raise UserError(f"{path}: no such image file")
    ref, ref_aovs = read_image(args.ref)
    test, _ = read_image(args.test)
    if ref.shape != test.shape:
        raise UserError(f"{args.test}: image is {test.shape[1]}x{test.shape[0]}, reference {args.ref} is "
                        f"{ref.shape[1]}x{ref.shape[0]}")
    try:
        masks = standard_masks(ref_aovs)
        if args.mask:
            unknown = [m for m in args.mask if m not in masks and m != "all"]
            if unknown:
                raise UserError(f"--mask: {unknown[0]!r} not available from {args.ref}; available: "
                                f"all, {', '.join(masks)}")
            masks = {k: v for k, v in masks.items() if k in args.mask}
        report = compare(ref, test, metrics=metrics, masks=masks)
        if args.error_maps:
            written = write_error_maps(Path(args.error_maps), Path(args.test).stem, ref, test)
    except ValueError as exc:
        raise UserError(f"{args.test}: {exc}") from None
    failures = check_thresholds(report, thresholds)
    if args.json:
        out = {"ref": args.ref, "test": args.test, "masks": report, "failures": failures}
        if args.error_maps:
            out["error_maps"] = {k: {f: str(p) for f, p in v.items()} for k, v in written.items()}
        _print_json(out)
    else:
        # One column per mask, one row per metric: masks are few, metrics many.
        rows = [["pixels", *(row["count"] for row in report.values())]]
        rows += [[m, *(_fmt(row.get(m)) for row in report.values())] for m in metrics]
        _table(f"{args.test} vs {args.ref}", ["metric", *report], rows)
        for f in failures:
            print(f"FAIL {f}", file=sys.stderr)
    return EXIT_FAILED if failures else EXIT_OK


def _fmt(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, dict):
        return "reject" if value.get("rejected") else "ok"
    return f"{value:.4g}"


# -- artefacts ------------------------------------------------------------------------------------------------

def cmd_artefacts(args) -> int:
    from harness.analysis.run import run_artefacts
    from harness.scene import load_scene

    load_scene(args.scene)
    kwargs = {}
    if args.orientations is not None:
        kwargs["orientations"] = args.orientations
    try:
        result = run_artefacts(args.scene, args.out, shadings=args.shading or ("flat", "gouraud", "phong"),
                               progress=None if args.json else (lambda msg: print(msg, file=sys.stderr)),
                               study=not args.no_study, **kwargs)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.json:
        _print_json(result)
        return EXIT_OK
    mach = result.get("mach") or {}
    rows = []
    for shading, m in (mach.get("shadings") or {}).items():
        rows.append([shading, _fmt(m.get("gradient_jump", {}).get("mean")), _fmt(m.get("band", {}).get("mean")),
                     _fmt(m.get("band", {}).get("max"))])
    if rows:
        _table(f"Mach bands: {args.scene}", ["shading", "gradient jump (mean)", "band ΔL* (mean)", "band ΔL* (max)"],
               rows)
    print(f"wrote {Path(args.out) / 'artefacts.json'} and figures: {', '.join(result.get('files', []))}")
    return EXIT_OK


# -- demo -----------------------------------------------------------------------------------------------------

def cmd_demo(args) -> int:
    from harness.demo import run_demo

    summary = run_demo(args.out, quiet=args.json)
    if args.json:
        _print_json(summary)
        return EXIT_OK
    rows = [[r[0], r[1], *(_fmt(v) for v in r[2:])] for r in summary["rows"]]
    _table("raster against the analytic Mitsuba reference", ["scene", "shading", "RMSE all", "RMSE interior",
                                                             "FLIP all", "max |Δ| highlight", "raster ms"], rows)
    print(f"report: {summary['report']}")
    return EXIT_OK


# -- bench ----------------------------------------------------------------------------------------------------

def cmd_bench_mitsuba(args) -> int:
    from harness.bench import bench_mitsuba

    result = bench_mitsuba(size=args.size, repeats=args.repeats, variant=args.variant)
    if args.json:
        _print_json(result)
        return EXIT_OK
    rows = [[name, f"{c['median_s'] * 1e3:.1f}", f"{c['compile_s']:.2f}"] for name, c in result["cases"].items()]
    _table(f"Mitsuba {result['variant']}, {args.size}², median of {args.repeats}", ["case", "ms", "first (s)"], rows)
    rows = [[k, f"{v:.3f}", "(extra output)" if k.endswith("aovs") else
             "ok" if v <= result["target_ratio"] else "SLOWER than target"] for k, v in result["ratios"].items()]
    _table(f"ratios (target <= {result['target_ratio']})", ["ours / built-in", "ratio", "verdict"], rows)
    return EXIT_OK


def cmd_bench_raster(args) -> int:
    from harness.bench import bench_raster

    for name, values in (("--triangles", args.triangles), ("--size", args.size)):
        if any(v < 1 for v in values or ()):
            raise UserError(f"{name}: must be >= 1")
    records = bench_raster(args.triangles or (1_000, 10_000, 100_000, 1_000_000), args.size or (512, 1024),
                           args.shading or ("flat", "gouraud", "phong"), repeats=args.repeats,
                           mitsuba=not args.no_mitsuba)
    if args.json:
        _print_json(records)
        return EXIT_OK
    rows = [[r["triangles"], f"{r['width']}²", r["shading"], f"{r['ms_per_frame']:.1f}", f"{r['triangles_per_s']:.3g}",
             _fmt(r["mitsuba_ms"]), _fmt(r["ratio"])] for r in records]
    _table(f"rasterizer, median of {args.repeats} after compilation (compile/cache load "
           f"{records[0]['compile_s']:.2f} s)", ["triangles", "size", "shading", "ms/frame", "triangles/s",
                                                   "Mitsuba ms (same mesh)", "raster / Mitsuba"], rows)
    return EXIT_OK


def cmd_bench_plans(args) -> int:
    from harness.plan import bench_plans

    size = None
    if args.size:
        try:
            w, h = (int(v) for v in args.size.lower().split("x"))
        except ValueError:
            raise UserError(f"--size: expected WIDTHxHEIGHT, got {args.size!r}") from None
        size = (w, h)
    result = bench_plans(_scene_args(args.scenes), repeats=args.repeats, resolution=size)
    if args.json:
        _print_json(result)
        return EXIT_OK
    rows = [[name, backend, f"{b['full_s'] * 1e3:.2f}", f"{b['minimal_s'] * 1e3:.2f}", f"{b['ratio']:.2f}"]
            for name, backends in result["scenes"].items() for backend, b in backends.items()]
    _table(f"minimal vs full render plan, median of {args.repeats}", ["scene", "backend", "full ms", "minimal ms",
                                                                      "minimal / full"], rows)
    print("geometric mean minimal / full: " + ", ".join(f"{k} {v:.2f}" for k, v in result["ratios"].items()))
    return EXIT_OK


def cmd_bench_refs(args) -> int:
    from harness.refs import bench_refs

    try:
        workers = [int(w) for w in args.workers.split(",")]
    except ValueError:
        raise UserError(f"--workers: expected a comma-separated list of integers, got {args.workers!r}") from None
    result = bench_refs(_scene_args(args.scenes), workers=workers, executor=args.executor,
                        scheduler=args.scheduler, repeat=args.repeat)
    if args.json:
        _print_json(result)
        return EXIT_OK
    rows = [[r["workers"], f"{r['seconds']:.2f}", f"{r['images_per_minute']:.0f}", f"{r['speedup']:.2f}"]
            for r in result["runs"]]
    _table(f"reference build, {result['items']} images, executor {result['executor']}",
           ["workers", "seconds", "images/min", "speed-up vs first"], rows)
    print(f"scaling ratio: {result['scaling']:.2f}")
    return EXIT_OK


# -- parser ---------------------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="harness", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    d = sub.add_parser("doctor", help="print variant, LLVM path and versions")
    d.add_argument("--variant", default="auto")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_doctor)

    r = sub.add_parser("render", help="render a scene to EXR (+ PNG preview)")
    r.add_argument("scene")
    r.add_argument("--backend", choices=("mitsuba", "raster"), default="mitsuba")
    r.add_argument("--out", required=True)
    r.add_argument("--geometry", choices=("analytic", "mesh"), default="analytic",
                   help="mitsuba: exact analytic shapes (truth) or the rasterizer's triangulation")
    r.add_argument("--mode", choices=("phong", "path"), default="phong")
    r.add_argument("--spp", type=int, default=1)
    r.add_argument("--variant", default="auto")
    r.add_argument("--shading", choices=("flat", "gouraud", "phong"), default="phong")
    r.add_argument("--interp", choices=("screen", "perspective"), default="screen",
                   help="raster: screen-space (the seed's scanline formulas) or perspective-correct interpolation")
    r.add_argument("--ssaa", type=int, default=1)
    r.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_render)

    refs = sub.add_parser("refs", help="reference sets").add_subparsers(dest="noun", required=True,
                                                                       parser_class=_Parser)
    b = refs.add_parser("build", help="render (or resume) a reference set")
    b.add_argument("scenes", nargs="*", help="scene files (default: the canonical scenes)")
    b.add_argument("--out", required=True)
    b.add_argument("--geometry", choices=("analytic", "mesh", "both"), default="both")
    b.add_argument("--mode", choices=("phong", "path"), default="phong")
    b.add_argument("--spp", type=int, default=1)
    b.add_argument("--variant", default="auto")
    b.add_argument("--workers", type=int, default=1)
    b.add_argument("--executor", choices=("local", "dask"), default="local")
    b.add_argument("--scheduler", default=None, help="dask scheduler address (default: a LocalCluster)")
    b.add_argument("--attempts", type=int, default=3, help="renders of an item whose worker dies before giving up")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_refs_build)
    v = refs.add_parser("verify", help="check a reference set against its manifest")
    v.add_argument("set")
    v.add_argument("--render", action="store_true",
                   help="also render each item again with the current code and compare the images (float32 "
                        "rounding tolerance; a difference is a problem 'differs')")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=cmd_refs_verify)

    c = sub.add_parser("compare", help="compare a test image with a reference, per mask")
    c.add_argument("ref", help="reference EXR (its AOVs give the masks)")
    c.add_argument("test", help="test image (.exr, .png or .npy)")
    c.add_argument("--metric", action="append", help="metric to compute (repeatable; default: the standard set)")
    c.add_argument("--mask", action="append", help="restrict to these masks (repeatable; default: all available)")
    c.add_argument("--fail-above", action="append", default=[], metavar="METRIC[@MASK]=VALUE",
                   help="exit 1 when the metric is above VALUE (below, for psnr and ssim)")
    c.add_argument("--error-maps", metavar="DIR", help="write EXR + PNG heat maps of the error here")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_compare)

    dm = sub.add_parser("demo", help="the main job: references, all shadings, comparisons, analyses, report")
    dm.add_argument("--out", default="out/demo")
    dm.add_argument("--json", action="store_true")
    dm.set_defaults(func=cmd_demo)

    a = sub.add_parser("artefacts", help="Mach bands, highlights and flat-shading errors of a scene")
    a.add_argument("scene")
    a.add_argument("--out", required=True, help="folder for artefacts.json and the figures")
    a.add_argument("--shading", action="append", choices=("flat", "gouraud", "phong"))
    a.add_argument("--orientations", type=int, default=None, help="sphere rotations averaged in the highlight sweep")
    a.add_argument("--no-study", action="store_true", help="skip the scene-independent flat-assumption study")
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_artefacts)

    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline of the same run)").add_subparsers(
        dest="noun", required=True, parser_class=_Parser)
    bm = bench.add_parser("mitsuba", help="our BSDF / emitter / integrator vs Mitsuba's built-ins")
    bm.add_argument("--size", type=int, default=512)
    bm.add_argument("--repeats", type=int, default=5)
    bm.add_argument("--variant", default="auto")
    bm.add_argument("--json", action="store_true")
    bm.set_defaults(func=cmd_bench_mitsuba)
    bra = bench.add_parser("raster", help="rasterizer ms/frame and triangles/s beside Mitsuba on the same mesh")
    bra.add_argument("--triangles", type=int, action="append", help="(repeatable; default 1e3, 1e4, 1e5, 1e6)")
    bra.add_argument("--size", type=int, action="append", help="image side (repeatable; default 512, 1024)")
    bra.add_argument("--shading", action="append", choices=("flat", "gouraud", "phong"))
    bra.add_argument("--repeats", type=int, default=5)
    bra.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba column")
    bra.add_argument("--json", action="store_true")
    bra.set_defaults(func=cmd_bench_raster)
    bp = bench.add_parser("plans", help="time saved by each scene's minimal render plan against modelling everything")
    bp.add_argument("scenes", nargs="*", help="scene files (default: the canonical scenes)")
    bp.add_argument("--repeats", type=int, default=5)
    bp.add_argument("--size", default="320x240", help="render size WIDTHxHEIGHT (default 320x240)")
    bp.add_argument("--json", action="store_true")
    bp.set_defaults(func=cmd_bench_plans)
    br = bench.add_parser("refs", help="reference-set build speed for 1, 2, … workers")
    br.add_argument("scenes", nargs="*", help="scene files (default: the canonical scenes)")
    br.add_argument("--workers", default="1,2")
    br.add_argument("--executor", choices=("local", "dask"), default="local")
    br.add_argument("--scheduler", default=None)
    br.add_argument("--repeat", type=int, default=1)
    br.add_argument("--json", action="store_true")
    br.set_defaults(func=cmd_bench_refs)
    import importlib

    for name in COMMAND_MODULES:
        importlib.import_module(name).add_commands(sub, _Parser)
    return p


print_json = _print_json
table = _table


def main(argv: list[str] | None = None) -> int:
    from harness import interrupts

    try:
        with interrupts.handled(), interrupts.unwrapped():
            args = build_parser().parse_args(argv)
            return args.func(args)
    except UserError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"harness: {interrupts.describe()}", file=sys.stderr)
        return interrupts.exit_status()
    except BrokenPipeError:  # e.g. `harness … --json | head`
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
