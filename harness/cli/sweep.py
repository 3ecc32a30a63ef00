"""``harness sweep``: measure the speed/accuracy trade-off of the rendering knobs, scene by scene."""

from __future__ import annotations

import math
import sys

from harness.bundled import SCENES_DIR
from harness.cli.console import (
    EXIT_FAILED,
    EXIT_OK,
    announce_raster_compiling,
    check_output_dir,
    int_option,
    plural,
    print_json,
    table,
)
from harness.errors import UserError
from harness.sweep import CLOCKS, DEFAULT_SCENES, MASKS, METRICS, PRESETS


def parse_budgets(items: list[str]) -> list[tuple[str, float]]:
    """``METRIC=VALUE`` strings -> (metric, limit) pairs; UserError naming ``--budget`` otherwise (also for a
    limit that is not finite: no config is under a NaN budget, every one under an infinite one)."""
    out = []
    for item in items:
        metric, sep, value = item.partition("=")
        if not sep or metric not in METRICS:
            raise UserError(f"--budget: expected METRIC=VALUE with METRIC one of {', '.join(METRICS)}, "
                            f"got {item!r}")
        try:
            limit = float(value)
        except ValueError:
            raise UserError(f"--budget: {item!r}: {value!r} is not a number") from None
        if not math.isfinite(limit):
            raise UserError(f"--budget: {item!r}: the limit must be a finite number, got {value}")
        out.append((metric, limit))
    return out


def cmd_sweep(args) -> int:
    from rich.progress import Progress

    from harness.scene.catalog import scene_path
    from harness.sweep.output import analyse, write_outputs
    from harness.sweep.run import run_sweep

    budgets = parse_budgets(args.budget)
    if args.threads < 0:
        raise UserError(f"--threads: must be 0 (all cores) or more, got {args.threads}")
    if args.clock == "cpu" and args.threads != 1:
        raise UserError("--clock cpu: times the rendering thread only; it needs --threads 1")
    scenes = [str(scene_path(s)) for s in args.scenes] or [str(SCENES_DIR / f"{name}.toml") for name in DEFAULT_SCENES]
    check_output_dir(args.out)
    announce_raster_compiling()
    with Progress(disable=args.json or not sys.stderr.isatty(), transient=True) as bar:
        task = bar.add_task("sweep", total=None)

        def progress(event, info):
            if event == "plan":
                bar.update(task, total=info["total"])
            else:
                bar.update(task, advance=1, description=f"{info['scene']}: {info['label']}")

        try:
            model = run_sweep(scenes, args.out, preset_name=args.preset, repeats=args.repeats,
                              threads=args.threads or None, progress=progress)
        except ValueError as exc:
            raise UserError(str(exc)) from None
    clock = args.clock if args.clock != "auto" else "cpu" if args.threads == 1 else "wall"
    model = analyse(model, metric=args.metric, mask=args.mask, clock=clock, budgets=budgets)
    files = write_outputs(args.out, model)
    answers = model.get("budget", [])
    if args.json:
        print_json({"out": args.out, "files": [str(f) for f in files], "budget": answers,
                    "scenes": [{k: s[k] for k in ("name", "hash", "summary", "pareto", "notes", "plot")}
                               for s in model["scenes"]]})
    else:
        for scene in model["scenes"]:
            print(f"{scene['name']}: {plural(len(scene['records']), 'config')}, plot {scene['plot']}")
            for sentence in scene["summary"]:
                print(f"  {sentence}")
        if answers:
            limits = ", ".join(f"{m} <= {v:g}" for m, v in budgets)
            rows = [[a["scene"], a["family"], a["label"] or "none under budget",
                     "–" if a["config"] is None else f"{a['seconds'] * 1e3:.3g}",
                     "–" if a["time_ratio"] is None else f"{a['time_ratio']:.2f}",
                     *("–" if a["errors"] is None else f"{a['errors'][m]:.4g}" for m, _ in budgets)]
                    for a in answers]
            columns = ["scene", "reference", "config", f"{clock} ms", "x baseline", *(m for m, _ in budgets)]
            table(f"cheapest config with {limits} on {args.mask}", columns, rows)
        print(f"wrote {', '.join(str(f) for f in files[:3])} and {plural(len(files) - 3, 'plot')}")
    infeasible = [a for a in answers if a["config"] is None]
    for a in infeasible:
        print(f"{a['scene']} ({a['family']}): no config is under the budget", file=sys.stderr)
    return EXIT_FAILED if infeasible else EXIT_OK


def add_commands(subparsers, parser_class) -> None:

    s = subparsers.add_parser("sweep", help="error against time of the rendering knobs, Pareto front")
    s.add_argument("scenes", nargs="*", help=f"scene files or bundled scene names (default: "
                                              f"{', '.join(DEFAULT_SCENES)})")
    s.add_argument("--out", required=True,
                   help="folder for sweep.json/.csv, summary.txt, <scene>/pareto.png; its results.jsonl "
                        "makes a rerun resume")
    s.add_argument("--preset", choices=PRESETS, default="quick")
    s.add_argument("--repeats", type=int_option("--repeats", 1), default=None,
                   help="timed renders per config, after a warm-up render (default: the preset's, 7 or 9)")
    s.add_argument("--budget", action="append", default=[], metavar="METRIC=VALUE",
                   help="report the cheapest config with METRIC <= VALUE (repeatable: all must hold); "
                        "exit 1 when none is")
    s.add_argument("--mask", choices=MASKS, default="all",
                   help="mask of the budget, the plots and the summary")
    s.add_argument("--metric", choices=METRICS, default="rmse", help="error of the plots and the summary")
    s.add_argument("--threads", type=int, default=1,
                   help="threads of the rasterizer and Mitsuba while timing (0: all cores; default 1, as "
                        "parallel kernels stall on a shared machine)")
    s.add_argument("--clock", choices=("auto", *CLOCKS), default="auto",
                   help="time that the front, summary and budget compare: CPU time of the rendering thread "
                        "(needs --threads 1; immune to other processes) or wall time; auto: cpu on one "
                        "thread, else wall")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_sweep)
