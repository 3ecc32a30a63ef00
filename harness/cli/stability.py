"""``harness stability [--strict] [--json]``: the sweep of extremes and the cosⁿα before/after table.

Exit 1 when a row fails, and with ``--strict`` (what CI and the tests use) also when a row was skipped (a
backend that could not run, e.g. Mitsuba without libLLVM): a skipped row is never counted as passed.
"""

from __future__ import annotations

import sys
import time

from harness.cli.console import EXIT_FAILED, EXIT_OK, print_json, table
from harness.text import fmt


def cmd_stability(args) -> int:
    from harness.shading.error_model import ACCURATE_FRACTION, accurate_up_to
    from harness.stability.cases import run_cases, summary
    from harness.stability.cosn import cos_power_table, issue_example

    start = time.perf_counter()
    cos_rows = cos_power_table()
    example = issue_example()
    rows = run_cases(progress=None if args.json or not sys.stderr.isatty() else
                     (lambda name: print(f"  {name}", file=sys.stderr)))
    seconds = time.perf_counter() - start
    failed = [r for r in rows if r.status == "FAIL"] + [r for r in cos_rows if not r.passed]
    skipped = [r for r in rows if r.skipped]
    counts = summary(rows)
    claims = {precision: accurate_up_to(precision) for precision in ("float32", "float64")}
    status = EXIT_FAILED if failed or (args.strict and skipped) else EXIT_OK
    if args.json:
        print_json({"passed": not failed, "strict": args.strict, "skipped": len(skipped), "seconds": seconds,
                    "summary": counts, "accurate_fraction": ACCURATE_FRACTION, "accurate_up_to_n": claims,
                    "cases": [r.to_dict() for r in rows], "cos_power": [r.to_dict() for r in cos_rows],
                    "cos_power_example": example})
        return status
    table("cosⁿα in float32 vs float64 on the same vectors: max relative error over 512 orientations",
          ["n", "α", "cosⁿα", "naive pow(R·V, n)", "stable exp(n·log1p(−|R−V|²/2))", "stable bound",
           "max value naive / stable", "verdict"],
          [[f"{r.n:g}", f"{r.alpha:g}", f"{r.exact:.4g}", fmt(r.naive_error, 2), fmt(r.stable_error, 2),
            f"{r.stable_bound:.2g}", f"{r.naive_max_value:.6g} / {r.stable_max_value:.6g}",
            "pass" if r.passed else "FAIL"] for r in cos_rows])
    print(f"cos({example['alpha']:g})^{example['n']:g}: exact {example['exact']:.6f}, naive float32 "
          f"{example['naive_float32']:.6f}, stable float32 {example['stable_float32']:.6f}")

    def cell(row, field):
        return "–" if row.verdict is None else getattr(row.verdict, field)

    table("stability sweep: each value in the error model's interval; errors as a fraction of the case's scale",
          ["case", "what", "backend", "precision", "max error", "allowed", "used", "accurate", "at threshold",
           "beyond precision", "finite?", "in interval?", "verdict"],
          [[r.case, r.what, r.backend, r.precision, fmt(r.verdict and r.verdict.max_error, 2),
            fmt(r.verdict and r.verdict.tolerance, 2), fmt(r.verdict and r.verdict.usage, 2), cell(r, "accurate"),
            cell(r, "at_threshold"), cell(r, "beyond_precision"),
            "–" if r.verdict is None else "yes" if r.verdict.finite else "NO",
            "–" if r.verdict is None else "yes" if r.verdict.within else "NO",
            r.note if r.skipped else r.status] for r in rows])
    table("rows per backend and precision", ["backend", "accurate", "bounded only", "failed", "skipped"],
          [[key, c["accurate"], c["bounded only"], c["FAIL"], c["skipped"]] for key, c in counts.items()])
    for precision, n in claims.items():
        print(f"{precision}: a highlight is accurate (error bound <= 1/{round(1 / ACCURATE_FRACTION)} of its peak) "
              f"up to n = {n:.2g}; beyond, finite and bounded only")
    verdict = f"{len(rows)} rows, {len(failed)} failed, {len(skipped)} skipped"
    if skipped and args.strict:
        verdict += " (--strict: a skipped row fails the run)"
    print(f"{verdict}, {seconds:.1f} s")
    return status


def add_commands(subparsers, parser_class) -> None:
    """Register ``harness stability``."""
    s = subparsers.add_parser("stability", help="finite, bounded and accurate at the extremes (sweep vs the oracle)")
    s.add_argument("--strict", action="store_true", help="exit 1 when a row was skipped (a backend could not run)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_stability)
