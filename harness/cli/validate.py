"""``harness validate --cmd …``: someone else's renderer on every scene and shading mode, judged per case."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from harness.cli.console import (
    EXIT_FAILED,
    EXIT_OK,
    check_output_dir,
    check_output_file,
    float_option,
    parse_size,
    print_json,
    table,
    translated,
)
from harness.text import fmt
from harness.vocabulary import (
    GEOMETRIES,
    REFERENCE_CACHE,
    REFERENCE_CACHE_ENV,
    SHADINGS,
    VALIDATE_BASELINE_FACTOR,
    VALIDATE_TIMEOUT,
)
from harness.vocabulary import IMAGE_FORMATS as OUTPUT_FORMATS

if TYPE_CHECKING:
    from harness.validate import Case


def table_rows(cases: Sequence[Case], against: str = "mesh") -> tuple[list[str], list[list[str]]]:
    """Columns and rows of the pass/fail table: per check, the value against the ``against`` reference (with
    ours and the limit) and against the other one (with ours)."""
    other = next(g for g in GEOMETRIES if g != against)
    keys = list(dict.fromkeys(c.key for case in cases if case.verdict for c in case.verdict.checks))
    columns = ["scene", "shading", "result"]
    for key in keys:
        columns += [f"{key} vs {against} (ours, limit)", f"{key} vs {other} (ours)"]
    columns += ["method (identified)", "diagnosis"]
    rows = []
    for case in cases:
        row = [case.scene, case.shading, "PASS" if case.passed else "FAIL"]
        checks = {c.key: c for c in case.verdict.checks} if case.verdict else {}
        against_other = case.verdict.other if case.verdict else {}
        for key in keys:
            c = checks.get(key)
            row.append(f"{fmt(c.value)} ({fmt(c.ours)}, {c.limit:.4g})" if c else "–")
            value, ours = against_other.get(key, (None, None))
            row.append(f"{fmt(value)} ({fmt(ours)})" if key in against_other else "–")
        row += [_method_cell(case), case.diagnosis]
        rows.append(row)
    return columns, rows


def _method_cell(case: Case) -> str:
    """The pipeline identified, and each convention named with its evidence: its distance and the runner-up's."""
    method = case.verdict.method if case.verdict else None
    if method is None:
        return "–"
    name = method.best if method.matches else f"none (nearest: {method.best})"
    evidence = [f"{factor} {found.value} {found.distance:.2g} vs {found.runner_up} {found.runner_up_distance:.2g}"
                for factor, found in method.factors.items() if factor in method.conventions]
    return "; ".join([name, *evidence])


def cmd_validate(args) -> int:
    from harness.metrics.thresholds import parse_thresholds
    from harness.scene.catalog import canonical_scene_paths
    from harness.validate import cache_dir_default, validate, write_junit

    with translated(thresholds="--fail-above"):
        thresholds = parse_thresholds(args.fail_above) if args.fail_above else None
    size = parse_size(args.size) if args.size else None
    output_range = _parse_range(args.output_range) if args.output_range else None
    scenes = args.scenes or [str(p) for p in canonical_scene_paths()]
    # Every output before the first case runs: a JUnit file that cannot be written is found now, not after
    # every renderer has run.
    check_output_dir(args.out)
    check_output_dir(args.cache or cache_dir_default(), "--cache")
    if args.junit:
        check_output_file(args.junit, "--junit")

    def progress(case: Case) -> None:
        if not args.json:
            print(f"{case.scene} {case.shading}: {'PASS' if case.passed else 'FAIL'} ({case.seconds:.2f} s)"
                  + ("" if case.passed else f" {case.diagnosis}"), file=sys.stderr)

    with translated(command="--cmd", shadings="--shading", refs_dir="--refs", cache_dir="--cache",
                    output_range="--output-range", bits="--bits"):
        cases = validate(args.cmd, scenes, shadings=args.shading or SHADINGS, out_dir=args.out,
                         thresholds=thresholds, against=args.against, timeout=args.timeout, refs_dir=args.refs,
                         cache_dir=args.cache, size=size, output_format=args.output_format,
                         output_range=output_range, bits=args.bits, require_method=not args.allow_other_method,
                         progress=progress)
    if args.junit:
        write_junit(args.junit, cases, args.cmd)
    failed = [c for c in cases if not c.passed]
    if args.json:
        print_json({"passed": not failed, "cases": [c.to_json() for c in cases]})
    else:
        columns, rows = table_rows(cases, args.against)
        table(f"harness validate: {len(cases) - len(failed)} of {len(cases)} passed "
              f"(thresholds against the {args.against} reference)", columns, rows)
        for case in failed:
            where = f"; maps in {case.case_dir}" if case.files else ""
            print(f"FAIL {case.scene} {case.shading}: {case.diagnosis}{where}", file=sys.stderr)
            if case.stderr_tail:
                print("  " + case.stderr_tail.replace("\n", "\n  "), file=sys.stderr)
        print(f"results: {Path(args.out) / 'validate.json'}")
        print(f"page: {Path(args.out) / 'index.html'}")
    return EXIT_FAILED if failed else EXIT_OK


def _parse_range(text: str) -> tuple[float, float]:
    from harness.errors import UserError

    try:
        low, high = (float(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--output-range: must be LO,HI (two numbers), got {text!r}") from None
    return low, high


def add_commands(subparsers, parser_class) -> None:
    """Register ``harness validate``."""
    v = subparsers.add_parser("validate", help="run an external renderer on every scene and shading mode and "
                                               "judge its images against the references")
    v.add_argument("--cmd", required=True,
                   help="renderer command with placeholders {scene} (scene.json), {scene_dir}, {out} (image "
                        "to write), {shading}, {width}, {height}, {name}, {python}")
    v.add_argument("--scenes", nargs="+", metavar="SCENE",
                   help="scene files or names of bundled scenes (default: the canonical scenes)")
    v.add_argument("--shading", action="append", choices=SHADINGS, help="repeatable; default all three")
    v.add_argument("--fail-above", action="append", default=[], metavar="METRIC[@MASK]=VALUE",
                   help="thresholds on the --against reference (default: rmse on interior and highlight "
                        f"<= {VALIDATE_BASELINE_FACTOR:g}× the harness rasterizer's + display rounding)")
    v.add_argument("--against", choices=GEOMETRIES, default="mesh",
                   help="reference the thresholds apply to: the same mesh (default) or the analytic truth")
    v.add_argument("--timeout", type=float_option("--timeout", 0.0, lo_open=True), default=VALIDATE_TIMEOUT,
                   metavar="S", help="seconds per run")
    v.add_argument("--junit", metavar="FILE", help="write JUnit XML here")
    v.add_argument("--out", default="harness-validate", metavar="DIR",
                   help="exported scenes, outputs, logs, failure maps, validate.json, index.html")
    v.add_argument("--refs", metavar="DIR", help="reference set to use (harness refs build --geometry both)")
    v.add_argument("--cache", metavar="DIR",
                   help=f"reference cache (default ${REFERENCE_CACHE_ENV} or {REFERENCE_CACHE})")
    v.add_argument("--size", metavar="WxH", help="override every scene's resolution")
    v.add_argument("--output-format", choices=OUTPUT_FORMATS, default="exr", help="the extension of {out}")
    v.add_argument("--output-range", metavar="LO,HI",
                   help="the renderer clips to [LO, HI]: judge it against references clipped alike "
                        "(default: detected from each image)")
    v.add_argument("--bits", type=int, metavar="B",
                   help="the renderer quantises to B linear bits (values k/(2^B - 1) in [0, 1]); default: detected")
    v.add_argument("--allow-other-method", action="store_true",
                   help="report, but do not fail, an image made otherwise than the scene says: another shading "
                        "method or specular model, or a convention of real pipelines (a transfer curve, clamped "
                        "terms, an infinite viewer, an exponent limit, the provoking vertex, ungated specular)")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=cmd_validate)
