"""The demo's inverse stage: the accuracy study of photometric stereo and the material fit."""

from __future__ import annotations

from pathlib import Path

from harness.demo._folder import relative
from harness.demo.stages import Stages


def run_inverse_section(out: Path, stages: Stages) -> dict:
    from harness.inverse.study import accuracy_study

    advance = stages.stage("inverse Phong (accuracy study)", 1)
    folder = out / "inverse"
    study = accuracy_study(folder, quick=True)
    advance()
    columns = ["factor", "value", "solver", "mean_deg", "median_deg", "p95_deg", "valid_fraction"]

    def cell(v):
        return None if isinstance(v, float) and v != v else v  # NaN (no pixels) shown as "–"

    fit_columns = ["fit", "iterations", "kd_error", "ks_error", "n_error"]
    return {
        "id": "inverse", "title": "Inverse Phong: normals and material from images",
        "text": ("Photometric stereo under the seed's model recovers a per-pixel normal and albedo from K images "
                 "under known lights (least squares on the Lambert term, specular and shadowed samples "
                 "rejected, ill-conditioned pixels flagged); the material fit recovers kd, ks and n through "
                 "Mitsuba's automatic differentiation of our plugins. Normal errors in degrees against the "
                 "reference's normal AOV."),
        "figures": [{"png": relative(folder / f, out), "caption": f} for f in study["files"] if f.endswith(".png")],
        "tables": [
            {"title": "normal recovery", "columns": columns,
             "rows": [[cell(r[c]) for c in columns] for r in study["rows"]]},
            {"title": "material fit (relative errors)", "columns": fit_columns,
             "rows": [[cell(r.get(c)) for c in fit_columns] for r in study["fits"]]},
        ],
    }
