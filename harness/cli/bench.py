"""``harness bench mitsuba|raster|plans|refs|startup``: benchmarks, as ratios against a baseline of the same run."""

from __future__ import annotations

import re

from harness.cli.console import (
    EXIT_OK,
    announce_raster_compiling,
    int_option,
    parse_size,
    print_json,
    scene_args,
    table,
)
from harness.errors import UserError
from harness.text import fmt
from harness.vocabulary import SHADINGS


def cmd_bench_mitsuba(args) -> int:
    from harness.bench.mitsuba import bench_mitsuba

    result = bench_mitsuba(size=args.size, repeats=args.repeats, variant=args.variant)
    if args.json:
        print_json(result)
        return EXIT_OK
    rows = [[name, f"{c['median_s'] * 1e3:.1f}", f"{c['compile_s']:.2f}"] for name, c in result["cases"].items()]
    table(f"Mitsuba {result['variant']}, {args.size}², median of {args.repeats}", ["case", "ms", "first (s)"], rows)
    goal = result["goal_ratio"]
    rows = [[k, f"{v:.3f}", "(extra output)" if k.endswith("aovs") else
             f"within {goal}x" if v <= goal else f"over {goal}x"] for k, v in result["ratios"].items()]
    table(f"ratios (design goal <= {goal}; informative, not a check)", ["ours / built-in", "ratio",
                                                                        f"vs {goal}x"], rows)
    return EXIT_OK


def cmd_bench_raster(args) -> int:
    from harness.bench.raster import bench_raster

    announce_raster_compiling()

    records = bench_raster(args.triangles or (1_000, 10_000, 100_000, 1_000_000), args.size or (512, 1024),
                           args.shading or SHADINGS, repeats=args.repeats,
                           mitsuba=not args.no_mitsuba, gl=not args.no_gl)
    if args.json:
        print_json(records)
        return EXIT_OK
    rows = [[r["triangles"], _size_label(r["width"], r["height"]), r["shading"], f"{r['ms_per_frame']:.1f}",
             f"{r['triangles_per_s']:.3g}", _number(r["gl_ms"], ".1f"), _number(r["gl_ratio"], ".2f"),
             fmt(r["mitsuba_ms"]), fmt(r["ratio"])] for r in records]
    renderers = sorted({r["gl_renderer"] for r in records if r["gl_renderer"]})
    table(f"rasterizer, median of {args.repeats} after compilation (compile/cache load "
          f"{records[0]['compile_s']:.2f} s)", ["triangles", "size", "shading", "ms/frame", "triangles/s",
                                                  "OpenGL ms", "ours / OpenGL", "Mitsuba ms (same mesh)",
                                                  "raster / Mitsuba"], rows)
    if renderers:
        draw_calls = sorted({r["gl_draw_calls"] for r in records if r["gl_renderer"]})
        print(f"OpenGL baseline: {', '.join(renderers)} (same triangles and shading, same run, frames "
              "alternating with ours)")
        print(f"  our frame: {records[0]['frame']}")
        print(f"  OpenGL's frame: {next(r['gl_frame'] for r in records if r['gl_frame'])}; draw calls per frame "
              f"here: {' or '.join(map(str, draw_calls))}")
    elif not args.no_gl:
        reasons = sorted({r["gl_unavailable"] for r in records if r["gl_unavailable"]})
        print(f"OpenGL baseline: {'; '.join(reasons)}")
    return EXIT_OK


def _number(value, spec: str) -> str:
    return fmt(None) if value is None else format(value, spec)


def _size_label(width: int, height: int) -> str:
    return f"{width}²" if width == height else f"{width}x{height}"


def bench_size(text: str) -> tuple[int, int]:
    """An argparse ``type`` for ``bench raster --size``: a side (``1024``: a square image) or WIDTHxHEIGHT
    (``1920x1080``); (width, height)."""
    if re.fullmatch(r"\s*[+-]?\d+\s*", text):
        side = int_option("--size", 1, MAX_SQUARE_SIDE)(text)
        return side, side
    if not re.search(r"[xX×]", text):
        raise UserError(f"--size: expected a side (e.g. 1024) or WIDTHxHEIGHT (e.g. 1920x1080), got {text!r}")
    return parse_size(text, "--size")


def cmd_bench_plans(args) -> int:
    from harness.bench.plans import bench_plans

    result = bench_plans(scene_args(args.scenes), repeats=args.repeats, resolution=parse_size(args.size))
    if args.json:
        print_json(result)
        return EXIT_OK
    rows = [[name, backend, f"{b['full_s'] * 1e3:.2f}", f"{b['minimal_s'] * 1e3:.2f}", f"{b['ratio']:.2f}"]
            for name, backends in result["scenes"].items() for backend, b in backends.items()]
    table(f"minimal vs full render plan, median of {args.repeats}", ["scene", "backend", "full ms", "minimal ms",
                                                                      "minimal / full"], rows)
    print("geometric mean minimal / full: " + ", ".join(f"{k} {v:.2f}" for k, v in result["ratios"].items()))
    return EXIT_OK


def cmd_bench_refs(args) -> int:
    from harness.bench.refs import bench_refs

    workers = None
    if args.workers is not None:
        try:
            workers = [int(w) for w in args.workers.split(",")]
        except ValueError:
            raise UserError(f"--workers: expected a comma-separated list of integers, got {args.workers!r}") \
                from None
        if min(workers) < 1:
            raise UserError(f"--workers: each count must be >= 1, got {args.workers}")
    result = bench_refs(scene_args(args.scenes), workers=workers, executor=args.executor,
                        scheduler=args.scheduler, repeat=args.repeat)
    if args.json:
        print_json(result)
        return EXIT_OK
    rows = [[r["workers"], f"{r['seconds']:.2f}", f"{r['images_per_minute']:.0f}", f"{r['speedup']:.2f}"]
            for r in result["runs"]]
    table(f"reference build, {result['items']} images, executor {result['executor']}",
           ["workers", "seconds", "images/min", "speed-up vs first"], rows)
    print(f"scaling ratio: {result['scaling']:.2f}")
    return EXIT_OK


def cmd_bench_startup(args) -> int:
    from harness.bench.startup import bench_startup

    result = bench_startup(repeats=args.repeats, cold=args.cold, suite=args.suite, only=tuple(args.only or ()))
    if args.json:
        print_json(result)
        return EXIT_OK
    rows = [*result["baselines"], *result["warm"], *(result["cold"] or []), *filter(None, [result["suite"]])]
    table(f"start-up: fresh processes of {result['python']} (python below), median of {args.repeats} "
          "(cold and suite: one run)", ["row", "command", "seconds", "min", "runs", "relative to", "ratio",
                                        "ratio to python"],
          [[r["name"], r["command"], _number(r["seconds"], ".3f"), _number(r["seconds_min"], ".3f"), r["repeats"],
            fmt(r["baseline"]), _number(r["ratio"], ".2f"), _number(r["ratio_to_python"], ".2f")] for r in rows])
    for r in rows:
        if r["exit_code"]:
            print(f"{r['name']}: exit {r['exit_code']} ({r['error']}); its times are of failed runs")
        if r.get("note"):
            print(f"{r['name']}: {r['note']}")
    if result["cold"]:
        cold = result["cold"]
        seconds = {(r["name"], k["kernel"]): k["self_seconds"] for r in cold for k in r["kernels"] or ()}
        kernels = sorted({kernel for _, kernel in seconds},
                         key=lambda kernel: -max(s for (_, k), s in seconds.items() if k == kernel))
        table("compile seconds per kernel with an empty numba cache (its own: without the kernels it called)",
              ["kernel", *(r["name"] for r in cold)],
              [[kernel, *(_number(seconds.get((r["name"], kernel)), ".2f") for r in cold)] for kernel in kernels]
              + [["all kernels", *(_number(r["compile_seconds"], ".2f") for r in cold)]])
    return EXIT_OK


#: The largest side of a square ``bench`` image: :data:`harness.scene.load.MAX_PIXELS` is 4096².
MAX_SQUARE_SIDE = 4096


def _triangles_option(text: str) -> int:
    """``--triangles``: an integer within the scene format's cap (imported only when the option is given)."""
    from harness.scene.load import MAX_TRIANGLES

    return int_option("--triangles", 1, MAX_TRIANGLES, integral_float=True)(text)


def add_commands(sub, Parser) -> None:
    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline of the same run)").add_subparsers(
        dest="noun", required=True, parser_class=Parser)
    bm = bench.add_parser("mitsuba", help="our BSDF / emitter / integrator vs Mitsuba's built-ins")
    bm.add_argument("--size", type=int_option("--size", 1, MAX_SQUARE_SIDE), default=512, help="image side")
    bm.add_argument("--repeats", type=int_option("--repeats", 1), default=5)
    bm.add_argument("--variant", default="auto")
    bm.add_argument("--json", action="store_true")
    bm.set_defaults(func=cmd_bench_mitsuba)
    bra = bench.add_parser("raster", help="rasterizer ms/frame and triangles/s beside OpenGL (Mesa llvmpipe) and "
                                          "Mitsuba on the same mesh")
    bra.add_argument("--triangles", type=_triangles_option,
                     action="append", help="(repeatable; default 1e3, 1e4, 1e5, 1e6)")
    bra.add_argument("--size", type=bench_size, action="append",
                     help="image side or WIDTHxHEIGHT, e.g. 1024 or 1920x1080 (repeatable; default 512, 1024)")
    bra.add_argument("--shading", action="append", choices=SHADINGS)
    bra.add_argument("--repeats", type=int_option("--repeats", 1), default=5)
    bra.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba column")
    bra.add_argument("--no-gl", action="store_true",
                     help="skip the OpenGL column (moderngl on Mesa's llvmpipe through EGL, when installed)")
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
    br.add_argument("--workers", help="comma-separated worker counts (default 1,2; none with --scheduler)")
    br.add_argument("--executor", choices=("local", "dask"), default="local")
    br.add_argument("--scheduler", default=None,
                    help="dask scheduler address: its cluster, as many workers as it has threads, is timed once")
    br.add_argument("--repeat", type=int_option("--repeat", 1), default=1)
    br.add_argument("--json", action="store_true")
    br.set_defaults(func=cmd_bench_refs)
    bs = bench.add_parser("startup", help="how long each verb takes to answer, in fresh processes, beside python's "
                                          "own start-up and the imports of NumPy and Mitsuba")
    bs.add_argument("--repeats", type=int_option("--repeats", 1), default=5)
    bs.add_argument("--only", action="append", metavar="ROW",
                    help="time only this warm row, e.g. help, plan, render-raster-phong, compare (repeatable; "
                         "default all; the baselines always run)")
    bs.add_argument("--cold", action="store_true",
                    help="also the first raster renders, compare and raster compile with an empty numba cache, "
                         "with each kernel's compile time (minutes)")
    bs.add_argument("--suite", action="store_true", help="also the test suite's wall time (a checkout only; minutes)")
    bs.add_argument("--json", action="store_true")
    bs.set_defaults(func=cmd_bench_startup)
