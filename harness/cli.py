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
import math
import sys
from pathlib import Path

from harness.errors import UserError
from harness.paths import check_output_dir, check_output_file
from harness.vocabulary import ENERGY_POLICIES

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints the usage block otherwise)
        raise UserError(f"{self.prog}: {message}")


#: Modules that add their own verbs: each has ``add_commands(subparsers, parser_class)``, whose handlers
#: take the parsed ``args`` and return an exit status. Helpers shared with them: :func:`print_json`,
#: :func:`table`, :class:`harness.errors.UserError`, ``EXIT_*``.
COMMAND_MODULES: tuple[str, ...] = ("harness.sweep.cli", "harness.plan", "harness.export", "harness.validate",
                                   "harness.stability.cli", "harness.inverse.cli")


def int_option(option: str, lo: int | None = None, hi: int | None = None, *, integral_float: bool = False):
    """An argparse ``type``: an integer within [``lo``, ``hi``], else a UserError naming ``option``.

    ``integral_float`` also takes an integral number written as a float (``1e3``, ``1e5``), as help texts
    write large counts.
    """
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
            if integral_float:
                try:
                    number = float(text)
                except ValueError:
                    number = math.nan
                if math.isfinite(number) and number.is_integer():
                    value = int(number)
        if value is None:
            kind = "an integer (e.g. 1000 or 1e3)" if integral_float else "an integer"
            raise UserError(f"{option}: expected {kind}, got {text!r}")
        if lo is not None and value < lo:
            raise UserError(f"{option}: must be >= {lo}, got {value}")
        if hi is not None and value > hi:
            raise UserError(f"{option}: must be <= {hi}, got {value}")
        return value

    return parse


def float_option(option: str, lo: float | None = None, *, lo_open: bool = False):
    """An argparse ``type``: a finite number >= ``lo`` (> ``lo`` with ``lo_open``), else a UserError naming
    ``option``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise UserError(f"{option}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise UserError(f"{option}: must be a finite number, got {text}")
        if lo is not None and (value <= lo if lo_open else value < lo):
            raise UserError(f"{option}: must be {'>' if lo_open else '>='} {lo:g}, got {value:g}")
        return value

    return parse


def plural(count: int, noun: str) -> str:
    """``1 problem``, ``2 problems``."""
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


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

#: ``render``'s options of each backend: dest -> (flag, default). Their argparse default is None, so that an
#: option of the other backend is refused instead of silently ignored; the defaults are filled in here.
MITSUBA_OPTIONS = {"geometry": ("--geometry", "analytic"), "mode": ("--mode", "phong"), "spp": ("--spp", 1),
                   "variant": ("--variant", "auto"), "energy": ("--energy", "scale")}
RASTER_OPTIONS = {"shading": ("--shading", "phong"), "interp": ("--interp", "screen"), "ssaa": ("--ssaa", 1),
                  "dtype": ("--dtype", "float32")}


def _backend_options(args) -> set[str]:
    """Refuse the other backend's options and fill in the defaults of this one's; returns the flags given."""
    own, other = (MITSUBA_OPTIONS, RASTER_OPTIONS) if args.backend == "mitsuba" else (RASTER_OPTIONS,
                                                                                       MITSUBA_OPTIONS)
    foreign = [flag for dest, (flag, _) in other.items() if getattr(args, dest) is not None]
    if foreign:
        backend = "raster" if args.backend == "mitsuba" else "mitsuba"
        raise UserError(f"{foreign[0]}: a {backend} option; it does not apply to --backend {args.backend}")
    given = {flag for dest, (flag, _) in own.items() if getattr(args, dest) is not None}
    for dest, (_, default) in own.items():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
    return given


def check_mode_options(mode: str, spp: int, energy_given: bool) -> None:
    """``--spp`` and ``--energy`` against ``--mode`` (render and refs build), before anything is rendered."""
    if mode == "phong" and spp != 1:
        raise UserError(f"--spp: --mode phong takes one deterministic sample at each pixel centre, got {spp}; "
                        "more samples need --mode path")
    if mode == "phong" and energy_given:
        raise UserError("--energy: applies to --mode path only (the local model takes any kd + ks)")


def path_energy(scene, policy: str):
    """``scene`` as path mode renders it (:func:`harness.scene.energy.energy_conserving`) and its scalings.

    ``policy="scale"`` says each scaling in one line on stderr; ``"error"`` refuses the first one.
    """
    from harness.scene.energy import energy_conserving

    scaled, scales = energy_conserving(scene)
    if scales and policy == "error":
        first = scales[0]
        raise UserError(f"{scene.file}: materials.{first.material}: kd + ks = {first.factor:g} > 1 in channel "
                        f"{first.channel}; path mode's normalized BSDF needs <= 1 (--energy scale divides kd "
                        f"and ks by {first.factor:g})")
    for scale in scales:
        print(f"harness: {scale.describe(str(scene.file))}", file=sys.stderr)
    return scaled, scales


def _first_colour(scene) -> tuple[str, tuple] | None:
    """The key and value of the first colour of ``scene`` that is not grey, or None."""
    colours = [("ambient.intensity", scene.ambient)]
    for name, mat in scene.materials.items():
        colours += [(f"materials.{name}.{k}", getattr(mat, k)) for k in ("ka", "kd", "ks")]
    colours += [(f"lights[{i}].intensity", light.intensity) for i, light in enumerate(scene.lights)]
    return next(((key, value) for key, value in colours if len(set(value)) > 1), None)


def warn_mono(scene, variant: str) -> None:
    """One line on stderr when a mono variant would render a scene with colours (they come out grey)."""
    if not variant.endswith("_mono"):
        return
    colour = _first_colour(scene)
    if colour:
        print(f"harness: warning: --variant {variant} renders one luminance channel, so {scene.file}'s colours "
              f"come out grey ({colour[0]} = {list(colour[1])}, and any other)", file=sys.stderr)


def _write_render(out: Path, rgb, aovs, metadata: dict) -> None:
    from harness.imageio import write_exr_image, write_png_preview

    out.parent.mkdir(parents=True, exist_ok=True)
    write_exr_image(out, rgb, aovs, metadata={k: json.dumps(v) if isinstance(v, dict) else str(v)
                                              for k, v in metadata.items()})
    write_png_preview(out.with_suffix(".png"), rgb)


def cmd_render(args) -> int:
    from harness.scene.catalog import resolve_scene

    given = _backend_options(args)
    out = Path(args.out)
    if out.suffix.lower() != ".exr":
        raise UserError(f"--out: must end in .exr, got {args.out}")
    check_output_file(out)
    check_output_file(out.with_suffix(".png"), "--out (its PNG preview)")
    if args.backend == "mitsuba":
        from harness.mitsuba.variant import check_variant

        check_mode_options(args.mode, args.spp, "--energy" in given)
        check_variant(args.variant)
    scene = resolve_scene(args.scene)  # validates before anything is written
    if args.backend == "mitsuba":
        from harness.mitsuba.render import render_scene

        warn_mono(scene, args.variant)
        rendered, scales = path_energy(scene, args.energy) if args.mode == "path" else (scene, [])
        result = render_scene(rendered, geometry=args.geometry, mode=args.mode, spp=args.spp,
                              variant=args.variant)
        meta = {"backend": "mitsuba", "variant": result.variant, "render_s": result.render_s, **result.params}
        if args.mode == "path":
            meta["energy"] = {s.material: s.factor for s in scales}
        rgb, aovs, seconds = result.rgb, result.aovs, result.render_s
    else:
        from harness.raster import render

        result = render(scene, shading=args.shading, interp=args.interp, ssaa=args.ssaa, dtype=args.dtype)
        seconds = sum(result.timings.values()) if getattr(result, "timings", None) else float("nan")
        meta = {"backend": "raster", "shading": args.shading, "interp": args.interp, "ssaa": args.ssaa,
                "dtype": args.dtype, "render_s": seconds}
        rgb, aovs = result.rgb, result.aovs
    meta["scene_hash"] = scene.content_hash()
    _write_render(out, rgb, aovs, {**meta, "render_s": f"{seconds:.6f}"})
    if args.json:
        _print_json({"out": args.out, "preview": str(out.with_suffix(".png")), **meta})
    else:
        print(f"wrote {args.out} and {out.with_suffix('.png')} ({seconds * 1e3:.1f} ms)")
    return EXIT_OK


# -- refs -----------------------------------------------------------------------------------------------------

def _scene_args(specs: list[str]) -> list[str]:
    """Scene files (or names of bundled scenes) as paths; the canonical scenes when none are given."""
    from harness.scene.catalog import scene_paths

    return [str(p) for p in scene_paths(specs)]


def cmd_refs_build(args) -> int:
    from rich.progress import Progress

    from harness import refs
    from harness.executors import WorkerLostError
    from harness.mitsuba.variant import check_variant
    from harness.scene import load_scene

    energy_given = args.energy is not None
    energy = args.energy or "scale"
    check_mode_options(args.mode, args.spp, energy_given)
    check_variant(args.variant)
    refs.check_executor(args.executor, args.scheduler, args.workers)
    check_output_dir(args.out)
    scenes = _scene_args(args.scenes)
    geometries = ("analytic", "mesh") if args.geometry == "both" else (args.geometry,)
    items = refs.plan(scenes, geometries=geometries, mode=args.mode, spp=args.spp)
    refs.check_keys(items)
    for s in scenes:  # every scene valid before the first render
        scene = load_scene(s)
        warn_mono(scene, args.variant)
        if args.mode == "path":
            path_energy(scene, energy)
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
        print(f"reference set {args.out}: {plural(len(manifest['items']), 'item')}, manifest "
              f"{Path(args.out) / refs.MANIFEST}")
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
        print(f"{args.set}: {plural(len(manifest['items']), 'item')}, every file present and unchanged{also}")
    else:
        _table(f"{args.set}: {plural(len(problems), 'problem')}", ["file", "problem", "detail"],
               [[p.file, p.kind, p.detail] for p in problems])
    return EXIT_OK if ok else EXIT_FAILED


# -- compare --------------------------------------------------------------------------------------------------

def cli_metrics() -> tuple[str, ...]:
    """The metrics the command line computes: all but ``z_test``, which needs per-pixel variances that no
    option supplies (call :func:`harness.metrics.z_test` from Python)."""
    from harness.metrics import DEFAULT_METRICS

    return DEFAULT_METRICS


def check_metric(name: str, option: str) -> None:
    allowed = cli_metrics()
    if name not in allowed:
        why = (" (it needs per-pixel variances, which no option supplies; call harness.metrics.z_test from "
               "Python)" if name == "z_test" else "")
        raise UserError(f"{option}: unknown metric {name!r}{why}; allowed: {', '.join(allowed)}")


def parse_thresholds(items: list[str], option: str = "--fail-above") -> list[tuple[str, str, float]]:
    """``METRIC=VALUE`` or ``METRIC@MASK=VALUE`` -> (metric, mask, value); the mask defaults to ``all``.

    The value must be finite (a NaN limit never fails, an infinite one always or never), the mask one of
    :data:`harness.metrics.masks.MASK_NAMES`.
    """
    from harness.metrics.masks import MASK_NAMES, is_mask_name

    out = []
    for item in items:
        key, sep, value = item.partition("=")
        metric, _, mask = key.partition("@")
        if not sep or not metric:
            raise UserError(f"{option}: expected METRIC=VALUE or METRIC@MASK=VALUE, got {item!r}")
        check_metric(metric, option)
        if mask and not is_mask_name(mask):
            raise UserError(f"{option}: {item!r}: unknown mask {mask!r}; masks: {', '.join(MASK_NAMES)}")
        try:
            limit = float(value)
        except ValueError:
            raise UserError(f"{option}: {item!r}: {value!r} is not a number") from None
        if not math.isfinite(limit):
            raise UserError(f"{option}: {item!r}: the limit must be a finite number, got {value}")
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


def _available(masks) -> str:
    return ", ".join(["all", *masks])


def cmd_compare(args) -> int:
    from harness.imageio import read_image
    from harness.metrics import compare, standard_masks, write_error_maps

    thresholds = parse_thresholds(args.fail_above)
    metrics = list(dict.fromkeys(args.metric or list(cli_metrics()) + [t[0] for t in thresholds]))
    for name in metrics:
        check_metric(name, "--metric")
    for path in (args.ref, args.test):
        if not Path(path).is_file():
            raise UserError(f"{path}: no such image file")
    if args.error_maps:
        check_output_dir(args.error_maps, "--error-maps")
    ref, ref_aovs = read_image(args.ref)
    test, _ = read_image(args.test)
    if ref.shape != test.shape:
        raise UserError(f"{args.test}: image is {test.shape[1]}x{test.shape[0]}, reference {args.ref} is "
                        f"{ref.shape[1]}x{ref.shape[0]}")
    try:
        masks = standard_masks(ref_aovs)
        for option, wanted in (("--mask", args.mask or []), ("--fail-above", [t[1] for t in thresholds])):
            unknown = [m for m in wanted if m not in masks and m != "all"]
            if unknown:
                raise UserError(f"{option}: {unknown[0]!r} not available from {args.ref}; available: "
                                f"{_available(masks)}")
        if args.mask:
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
    from harness.scene.catalog import scene_path

    scene = scene_path(args.scene)
    check_output_dir(args.out)
    load_scene(scene)
    kwargs = {}
    for name in ("orientations", "tessellations", "exponents"):
        if getattr(args, name) is not None:
            kwargs[name] = getattr(args, name)
    try:
        result = run_artefacts(scene, args.out, shadings=args.shading or ("flat", "gouraud", "phong"),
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

    check_output_dir(args.out)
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
    goal = result["goal_ratio"]
    rows = [[k, f"{v:.3f}", "(extra output)" if k.endswith("aovs") else
             f"within {goal}x" if v <= goal else f"over {goal}x"] for k, v in result["ratios"].items()]
    _table(f"ratios (design goal <= {goal}; informative, not a check)", ["ours / built-in", "ratio",
                                                                        f"vs {goal}x"], rows)
    return EXIT_OK


def cmd_bench_raster(args) -> int:
    from harness.bench import bench_raster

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
    from harness.export import parse_size
    from harness.plan import bench_plans

    result = bench_plans(_scene_args(args.scenes), repeats=args.repeats, resolution=parse_size(args.size))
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
    if min(workers) < 1:
        raise UserError(f"--workers: each count must be >= 1, got {args.workers}")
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

#: ``--ssaa``: K × K samples per pixel, at most 16 × 16. The time grows with K² (a 512² image at K = 16 takes
#: 17 s and 0.5 GB on 2 cores); K = 1000 at 160 x 120 would be 1.9·10¹⁰ samples.
MAX_SSAA = 16
#: The largest side of a square ``bench`` image: :data:`harness.scene.load.MAX_PIXELS` is 4096².
MAX_SQUARE_SIDE = 4096


def build_parser() -> argparse.ArgumentParser:
    from harness.scene.load import MAX_TRIANGLES

    p = _Parser(prog="harness", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    d = sub.add_parser("doctor", help="print variant, LLVM path and versions")
    d.add_argument("--variant", default="auto")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_doctor)

    r = sub.add_parser("render", help="render a scene to EXR (+ PNG preview)")
    # The backends' options default to None (MITSUBA_OPTIONS, RASTER_OPTIONS hold the defaults): one given
    # for the other backend is refused.
    r.add_argument("scene", help="scene file or bundled scene name")
    r.add_argument("--backend", choices=("mitsuba", "raster"), default="mitsuba")
    r.add_argument("--out", required=True)
    r.add_argument("--geometry", choices=("analytic", "mesh"),
                   help="mitsuba: exact analytic shapes (truth, the default) or the rasterizer's triangulation")
    r.add_argument("--mode", choices=("phong", "path"), help="mitsuba: the local model (default) or path tracing")
    r.add_argument("--spp", type=int_option("--spp", 1), help="mitsuba, path mode: samples per pixel (default 1)")
    r.add_argument("--variant", help="mitsuba: a Mitsuba RGB or mono variant (default auto)")
    r.add_argument("--energy", choices=ENERGY_POLICIES,
                   help="mitsuba, path mode: a material with kd + ks > 1 is scaled down to 1 (scale, the "
                        "default; said on stderr) or refused (error)")
    r.add_argument("--shading", choices=("flat", "gouraud", "phong"), help="raster (default phong)")
    r.add_argument("--interp", choices=("screen", "perspective"),
                   help="raster: screen-space (the seed's scanline formulas, the default) or perspective-correct "
                        "interpolation")
    r.add_argument("--ssaa", type=int_option("--ssaa", 1, MAX_SSAA),
                   help="raster: K x K samples per pixel (default 1)")
    r.add_argument("--dtype", choices=("float32", "float64"), help="raster (default float32)")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_render)

    refs = sub.add_parser("refs", help="reference sets").add_subparsers(dest="noun", required=True,
                                                                       parser_class=_Parser)
    b = refs.add_parser("build", help="render (or resume) a reference set")
    b.add_argument("scenes", nargs="*", help="scene files or bundled scene names (default: the canonical scenes)")
    b.add_argument("--out", required=True)
    b.add_argument("--geometry", choices=("analytic", "mesh", "both"), default="both")
    b.add_argument("--mode", choices=("phong", "path"), default="phong")
    b.add_argument("--spp", type=int_option("--spp", 1), default=1, help="samples per pixel (path mode)")
    b.add_argument("--variant", default="auto")
    b.add_argument("--energy", choices=ENERGY_POLICIES,
                   help="path mode: scale materials with kd + ks > 1 down (default) or refuse them")
    b.add_argument("--workers", type=int_option("--workers", 1), default=1)
    b.add_argument("--executor", choices=("local", "dask"), default="local")
    b.add_argument("--scheduler", default=None, help="dask scheduler address (default: a LocalCluster)")
    b.add_argument("--attempts", type=int_option("--attempts", 1), default=3,
                   help="renders of an item whose worker dies before giving up")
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
    a.add_argument("scene", help="scene file or bundled scene name")
    a.add_argument("--out", required=True, help="folder for artefacts.json and the figures")
    a.add_argument("--shading", action="append", choices=("flat", "gouraud", "phong"))
    a.add_argument("--orientations", type=int_option("--orientations", 1), default=None,
                   help="sphere rotations averaged in the highlight sweep")
    a.add_argument("--tessellation", dest="tessellations", type=int_option("--tessellation", 3, 4096),
                   action="append", help="tessellations of the highlight sweep (repeatable; default 4 to 64)")
    a.add_argument("--exponent", dest="exponents", type=float_option("--exponent", 0.0, lo_open=True),
                   action="append", help="specular exponents n of the highlight sweep (repeatable; default 10, "
                                         "30, 100, 300)")
    a.add_argument("--no-study", action="store_true", help="skip the scene-independent flat-assumption study")
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_artefacts)

    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline of the same run)").add_subparsers(
        dest="noun", required=True, parser_class=_Parser)
    bm = bench.add_parser("mitsuba", help="our BSDF / emitter / integrator vs Mitsuba's built-ins")
    bm.add_argument("--size", type=int_option("--size", 1, MAX_SQUARE_SIDE), default=512, help="image side")
    bm.add_argument("--repeats", type=int_option("--repeats", 1), default=5)
    bm.add_argument("--variant", default="auto")
    bm.add_argument("--json", action="store_true")
    bm.set_defaults(func=cmd_bench_mitsuba)
    bra = bench.add_parser("raster", help="rasterizer ms/frame and triangles/s beside Mitsuba on the same mesh")
    bra.add_argument("--triangles", type=int_option("--triangles", 1, MAX_TRIANGLES, integral_float=True),
                     action="append", help="(repeatable; default 1e3, 1e4, 1e5, 1e6)")
    bra.add_argument("--size", type=int_option("--size", 1, MAX_SQUARE_SIDE), action="append",
                     help="image side (repeatable; default 512, 1024)")
    bra.add_argument("--shading", action="append", choices=("flat", "gouraud", "phong"))
    bra.add_argument("--repeats", type=int_option("--repeats", 1), default=5)
    bra.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba column")
    bra.add_argument("--json", action="store_true")
    bra.set_defaults(func=cmd_bench_raster)
    bp = bench.add_parser("plans", help="time saved by each scene's minimal render plan against modelling everything")
    bp.add_argument("scenes", nargs="*", help="scene files or bundled scene names (default: the canonical scenes)")
    bp.add_argument("--repeats", type=int_option("--repeats", 1), default=5)
    bp.add_argument("--size", default="320x240", help="render size WIDTHxHEIGHT (default 320x240)")
    bp.add_argument("--json", action="store_true")
    bp.set_defaults(func=cmd_bench_plans)
    br = bench.add_parser("refs", help="reference-set build speed for 1, 2, … workers")
    br.add_argument("scenes", nargs="*", help="scene files or bundled scene names (default: the canonical scenes)")
    br.add_argument("--workers", default="1,2")
    br.add_argument("--executor", choices=("local", "dask"), default="local")
    br.add_argument("--scheduler", default=None)
    br.add_argument("--repeat", type=int_option("--repeat", 1), default=1)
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
