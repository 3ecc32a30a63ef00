"""The demo's stability stage: cosⁿ in float32 and the extremes, both backends in both precisions."""

from __future__ import annotations

from harness.demo.stages import Stages


def run_stability_section(stages: Stages) -> dict:
    from harness.stability.cases import run_cases
    from harness.stability.cosn import cos_power_table, issue_example

    advance = stages.stage("numerical stability", 1)
    cos_rows, example, rows = cos_power_table(), issue_example(), run_cases()
    advance()

    def num(x):
        return None if x is None else float(x)

    failed = sum(not r.passed for r in rows)
    return {
        "id": "stability", "title": "Numerical stability at the extremes",
        "text": (f"cos({example['alpha']:g})^{example['n']:g} is {example['exact']:.6f}; the naive float32 "
                 f"pow(R·V, n) gives {example['naive_float32']:.6f}, the stable "
                 f"exp(n·log1p(−|R−V|²/2)) used by every backend {example['stable_float32']:.6f}. The sweep "
                 f"of extremes ({len(rows)} rows, {failed} failed) checks that both backends in both precisions "
                 "stay finite, bounded and within tolerance of the float64 oracle."),
        "tables": [
            {"title": "cosⁿα in float32: max relative error over 512 orientations",
             "columns": ["n", "α", "naive pow", "stable", "verdict"],
             "rows": [[r.n, r.alpha, num(r.naive_error), num(r.stable_error), "pass" if r.passed else "FAIL"]
                      for r in cos_rows]},
            {"title": "extremes: error against the float64 oracle (fraction of the case's scale)",
             "columns": ["case", "backend", "precision", "max error", "tolerance", "verdict"],
             "rows": [[r.case, r.backend, r.precision, num(r.verdict and r.verdict.max_error),
                       num(r.verdict and r.verdict.tolerance), r.note or ("pass" if r.passed else "FAIL")]
                      for r in rows]},
        ],
    }
