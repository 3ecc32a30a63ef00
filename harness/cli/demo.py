"""``harness demo``: the main job (references, every shading, comparisons, analyses, the report)."""

from __future__ import annotations

from harness.cli.console import (
    EXIT_OK,
    add_size_options,
    announce_raster_compiling,
    check_output_dir,
    print_json,
    size_options,
    table,
)
from harness.text import fmt


class StageBars:
    """The demo's progress as one rich bar per stage, on stderr (a :data:`harness.demo.Progress`)."""

    def __init__(self, quiet: bool):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bars = Progress(TextColumn("{task.description:<34}"), BarColumn(), MofNCompleteColumn(),
                             TimeElapsedColumn(), console=Console(stderr=True, quiet=quiet), disable=quiet)
        self.tasks: dict[str, int] = {}

    def __enter__(self):
        self.bars.__enter__()
        return self

    def __exit__(self, *exc):
        self.bars.__exit__(*exc)

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage not in self.tasks:
            self.tasks[stage] = self.bars.add_task(stage, total=total)
        self.bars.update(self.tasks[stage], completed=done, total=total)


def cmd_demo(args) -> int:
    from harness.demo import run_demo, scene_sizes

    size, scale = size_options(args)
    scene_sizes(size, scale)  # a bad size or scale is one line before the progress bars start
    check_output_dir(args.out)
    announce_raster_compiling()
    with StageBars(quiet=args.json) as bars:
        summary = run_demo(args.out, progress=bars, size=size, scale=scale)
    if args.json:
        print_json(summary)
        return EXIT_OK
    rows = [[r[0], r[1], *(fmt(v) for v in r[2:])] for r in summary["rows"]]
    table("raster against the analytic Mitsuba reference", summary["columns"], rows)
    print(f"report: {summary['report']}")
    return EXIT_OK


def add_commands(sub, Parser) -> None:
    dm = sub.add_parser("demo", help="the main job: references, all shadings, comparisons, analyses, report")
    dm.add_argument("--out", default="out/demo")
    add_size_options(dm, "each canonical scene's")
    dm.add_argument("--json", action="store_true")
    dm.set_defaults(func=cmd_demo)
