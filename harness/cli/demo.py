"""``harness demo``: the main job (references, every shading, comparisons, analyses, the report)."""

from __future__ import annotations

from harness.cli.console import EXIT_OK, check_output_dir, print_json, table
from harness.text import fmt


def cmd_demo(args) -> int:
    from harness.demo import run_demo

    check_output_dir(args.out)
    summary = run_demo(args.out, quiet=args.json)
    if args.json:
        print_json(summary)
        return EXIT_OK
    rows = [[r[0], r[1], *(fmt(v) for v in r[2:])] for r in summary["rows"]]
    table("raster against the analytic Mitsuba reference", ["scene", "shading", "RMSE all", "RMSE interior",
                                                             "FLIP all", "max |Δ| highlight", "raster ms"], rows)
    print(f"report: {summary['report']}")
    return EXIT_OK


def add_commands(sub, Parser) -> None:
    dm = sub.add_parser("demo", help="the main job: references, all shadings, comparisons, analyses, report")
    dm.add_argument("--out", default="out/demo")
    dm.add_argument("--json", action="store_true")
    dm.set_defaults(func=cmd_demo)
