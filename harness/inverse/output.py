"""Files written by the inverse commands: normal maps (EXR + PNG), diagnostic maps, convergence plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from harness.imageio import split_aovs, srgb_decode, write_exr, write_png_preview
from harness.inverse.photometric import STATUS, PhotometricResult, angular_error_deg, error_stats
from harness.jsonio import write_json


def write_normal_png(path: str | Path, normals: np.ndarray) -> None:
    """A normal map as an 8-bit PNG: ``(N + 1) / 2`` per component (the usual encoding), black where NaN."""
    encoded = np.where(np.isfinite(normals), (np.nan_to_num(normals) + 1.0) / 2.0, 0.0)
    # write_png_preview sRGB-encodes linear values; decoding first stores the encoded values themselves.
    write_png_preview(path, srgb_decode(encoded))


def write_map_png(path: str | Path, values: np.ndarray, *, label: str, log: bool = False,
                  cmap: str = "magma", categories: tuple[str, ...] | None = None) -> None:
    """A scalar map as a false-colour PNG with a colour bar; NaN pixels are grey.

    ``categories`` names the integer values ``0 .. len - 1`` (one colour and one colour-bar tick each).
    """
    import matplotlib
    import matplotlib.colors as colors

    from harness.figures import figure as new_figure
    from harness.figures import save_figure

    values = np.asarray(values, dtype=np.float64)
    finite = values[np.isfinite(values)]
    norm = None
    colour_map = matplotlib.colormaps[cmap]
    if categories is not None:
        colour_map = colors.ListedColormap(matplotlib.colormaps["tab10"].colors[:len(categories)])
        norm = colors.BoundaryNorm(np.arange(len(categories) + 1) - 0.5, len(categories))
    elif log and finite.size and finite.max() > 0:
        positive = finite[finite > 0]
        norm = colors.LogNorm(vmin=max(positive.min(), positive.max() * 1e-6), vmax=positive.max())
        values = np.where(values > 0, values, np.nan)
    colour_map = colour_map.with_extremes(bad="0.5")
    figure = new_figure((5, 4), dpi=100, layout="tight")
    axes = figure.subplots()
    shown = axes.imshow(np.ma.masked_invalid(values), cmap=colour_map, norm=norm, interpolation="nearest")
    axes.set_axis_off()
    bar = figure.colorbar(shown, ax=axes, label=label)
    if categories is not None:
        bar.set_ticks(range(len(categories)), labels=list(categories))
    save_figure(figure, path)


def photometric_summary(result: PhotometricResult, truth_normals: np.ndarray | None = None) -> dict:
    """Pixel counts per status, residual/condition/uncertainty statistics, albedo and normal errors."""
    valid = result.valid
    formed = np.isfinite(result.normals[..., 0])

    def spread(values, where):
        picked = values[where & np.isfinite(values)]
        if picked.size == 0:
            return {"median": None, "p95": None, "max": None}
        return {"median": float(np.median(picked)), "p95": float(np.percentile(picked, 95)),
                "max": float(picked.max())}

    summary = {
        "status": result.status_counts(),
        "residual_rms": spread(result.residual_rms, valid),
        "condition": spread(result.condition, formed),
        "uncertainty_deg": spread(result.uncertainty, valid),
        "albedo_median": [float(np.median(result.albedo[..., c][valid])) if valid.any() else None
                          for c in range(result.albedo.shape[-1])],
        "samples": {"shadowed": int(result.shadowed.sum()), "rejected": int(result.rejected.sum()),
                    "used": int(result.used.sum())},
    }
    if truth_normals is not None:
        errors = angular_error_deg(result.normals, truth_normals)
        summary["normal_error_deg"] = {"valid": error_stats(errors, valid),
                                       "all_formed": error_stats(errors, formed)}
    return summary


def write_photometric(out_dir: str | Path, result: PhotometricResult, *,
                      truth_normals: np.ndarray | None = None, metadata: dict | None = None) -> dict:
    """Write ``normals.exr`` (every map), PNGs of the normals, albedo and diagnostics, ``photometric.json``.

    Returns the summary (as :func:`photometric_summary`, plus ``files`` and ``metadata``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    maps = {"normal": result.normals, "albedo": result.albedo, "ambient": result.ambient,
            "residual_rms": result.residual_rms, "condition": result.condition,
            "uncertainty": result.uncertainty, "status": result.status.astype(np.float32),
            "used_count": result.used.sum(axis=0).astype(np.float32)}
    if truth_normals is not None:
        maps["normal_error_deg"] = angular_error_deg(result.normals, truth_normals)
    write_exr(out / "normals.exr", split_aovs(maps),
              metadata={"status_codes": json.dumps(list(STATUS))})
    write_normal_png(out / "normals.png", result.normals)
    albedo = np.clip(np.nan_to_num(result.albedo), 0, None)
    write_png_preview(out / "albedo.png", albedo if albedo.shape[-1] == 3 else albedo[..., 0])
    write_map_png(out / "residual.png", np.where(result.status == 1, np.nan, result.residual_rms),
                  label="RMS residual (image units)")
    write_map_png(out / "condition.png", np.where(np.isfinite(result.condition), result.condition, np.nan),
                  label="condition number of the lights in use", log=True, cmap="viridis")
    write_map_png(out / "status.png", result.status.astype(float), label="pixel status", categories=STATUS)
    files = ["normals.exr", "normals.png", "albedo.png", "residual.png", "condition.png", "status.png"]
    if truth_normals is not None:
        write_map_png(out / "normal_error.png", maps["normal_error_deg"], label="normal error (degrees)")
        files.append("normal_error.png")
    summary = photometric_summary(result, truth_normals)
    summary["metadata"] = metadata or {}
    summary["files"] = files + ["photometric.json"]
    write_json(out / "photometric.json", summary)
    return summary


def plot_convergence(path: str | Path, fits: dict) -> None:
    """Loss and (with a truth) parameter error per iteration, one line per fit (``label -> FitResult``)."""
    from harness.figures import figure as new_figure
    from harness.figures import save_figure

    with_errors = any(fit.errors for fit in fits.values())
    figure = new_figure((11 if with_errors else 6, 4), dpi=100, layout="tight")
    axes = figure.subplots(1, 2 if with_errors else 1, squeeze=False)
    loss_axes = axes[0, 0]
    colours = {label: f"C{i}" for i, label in enumerate(fits)}
    styles = {"kd": "-", "ks": "--", "n": ":", "ka": "-.", "normals": "-"}
    for label, fit in fits.items():
        loss_axes.semilogy(np.maximum(fit.history["loss"], 1e-16), color=colours[label], label=label)
    loss_axes.set(xlabel="iteration", ylabel="loss (mean squared error)", title="loss")
    loss_axes.grid(True, which="both", alpha=0.3)
    loss_axes.legend(fontsize=8)
    if with_errors:
        error_axes = axes[0, 1]
        for label, fit in fits.items():
            for name, values in fit.errors.items():
                unit = "°" if name == "normals" else "relative"
                error_axes.semilogy(np.maximum(values, 1e-12), styles[name], color=colours[label],
                                    label=f"{label}: {name} ({unit})")
        error_axes.set(xlabel="iteration", ylabel="error against the truth", title="parameter error")
        error_axes.grid(True, which="both", alpha=0.3)
        error_axes.legend(fontsize=7)
    save_figure(figure, path)
