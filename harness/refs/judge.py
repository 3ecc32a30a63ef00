"""Judging an item rendered again with the current code against its EXR in the set, by the error model.

Both are renders of correct float32 code (:mod:`harness.shading.error_model`, Mitsuba's precision): the same
pixels hit the same objects (``object_id`` exactly), their hit points lie within
:func:`~harness.shading.error_model.hit_point_error` of each other, and their normals within the change of
the committed normal field over that distance (its largest change to a neighbouring pixel per unit of
distance, from the committed image itself) plus two normalisations. In direct mode each term rendered now
must lie in the model's interval of the oracle at the committed hit point, with the measured distance
between the two hit points and normals as input uncertainty, widened by its own interval's width (and the
shadow rays' uncertainty): a change in the physics falls outside, rounding does not. Path mode, a sum of
spp samples from the same seeds, may differ in the summation's order only: spp·u of the peak.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.registry import DEFAULT_INTEGRATOR_MODE, TERMS, integrator_mode


def render_differences(exr: Path, key: str, record: dict, scene) -> list[str]:
    """Render item ``key`` (its ``record``, its current ``scene``) again and compare it with ``exr``: one
    sentence per quantity out of the error model's bounds (module docstring), naming the item, the quantity
    and how it differs; empty when the two agree."""
    from harness.imageio import aov, read_exr
    from harness.mitsuba.render import render_scene
    from harness.shading import error_model as E
    from harness.shading.visibility import uncertain_visibility

    item = record["item"]
    result = render_scene(scene, geometry=item["geometry"], mode=integrator_mode(item["mode"]), spp=item["spp"],
                          variant=record.get("variant", "auto"))
    committed = read_exr(exr)
    if committed["R"].shape != result.rgb.shape[:2]:
        return [f"item {key}: {committed['R'].shape[::-1]} pixels in the file, {result.rgb.shape[1::-1]} rendered "
                "now"]
    try:
        old = {name: aov(committed, name).astype(np.float64) for name in result.aovs}
    except KeyError as exc:
        return [f"item {key}: the file lacks a channel rendered now ({exc})"]
    old["rgb"] = np.stack([committed[c] for c in "RGB"], axis=-1).astype(np.float64)
    new = {name: np.asarray(v, dtype=np.float64) for name, v in result.aovs.items()} | {"rgb": result.rgb}

    ids_old, ids_new = np.rint(old["object_id"]).astype(np.int64), np.rint(new["object_id"]).astype(np.int64)
    if (ids_old != ids_new).any():
        y, x = np.argwhere(ids_old != ids_new)[0]
        return [f"item {key}, object_id: {int((ids_old != ids_new).sum())} pixels hit another object than in the "
                f"file; e.g. (x={x}, y={y}): rendered {ids_new[y, x]}, file {ids_old[y, x]}"]
    covered = ids_old > 0
    differences = []
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    p_old, p_new = old["position"][covered], new["position"][covered]
    n_old, n_new = old["normal"][covered], new["normal"][covered]
    apart = np.linalg.norm(p_new - p_old, axis=1)
    allowed = E.hit_point_error(p_old, n_old, eye)
    over = np.zeros(covered.shape, dtype=bool)
    over[covered] = apart > allowed
    if over.any():
        differences.append(f"item {key}, position: {int(over.sum())} hit points moved beyond float32 rounding "
                           f"(largest {apart.max():.3g})")
    turned = np.linalg.norm(n_new - n_old, axis=1)
    turn_allowed = 2 * E.NORMALIZE_ULPS * E.MITSUBA.u + _normal_change_rate(old["normal"], old["position"],
                                                                           ids_old)[covered] * allowed
    if (turned > turn_allowed).any():
        differences.append(f"item {key}, normal: {int((turned > turn_allowed).sum())} normals turned beyond "
                           f"rounding (largest {turned.max():.3g})")
    if integrator_mode(item["mode"]) != DEFAULT_INTEGRATOR_MODE:
        peak = max(float(np.abs(old["rgb"]).max()), float(np.abs(new["rgb"]).max()))
        bound = item["spp"] * E.UNIT_ROUNDOFF["float32"] * peak
        difference = np.abs(new["rgb"] - old["rgb"]).max(axis=-1)
        if (difference > bound).any():
            differences.append(f"item {key}, rgb: {int((difference > bound).sum())} pixels differ by more than "
                               f"{bound:.3g} (largest {difference.max():.3g})")
        return differences
    visibility = uncertain_visibility(scene, geometry=item["geometry"])
    index = ids_old[covered] - 1
    at_old = E.term_bounds(scene, p_old, n_old, index, E.MITSUBA, position_error=apart, normal_error=turned,
                           visibility=visibility)
    own = E.term_bounds(scene, p_new, n_new, index, E.MITSUBA, visibility=visibility)
    for k, term in enumerate(TERMS):
        values = new[term][covered]
        low, high = at_old.low[:, k] - own.width[:, k], at_old.high[:, k] + own.width[:, k]
        out = ((values < low) | (values > high)).any(axis=-1)
        if out.any():
            worst = int(np.argmax(np.where(out, np.abs(values - old[term][covered]).max(axis=-1), -1.0)))
            was = old[term][covered][worst]
            differences.append(f"item {key}, {term}: {int(out.sum())} pixels outside the error model's interval "
                               f"around the file's values; e.g. rendered {values[worst].round(9).tolist()}, file "
                               f"{was.round(9).tolist()}, allowed [{low[worst].round(9).tolist()}, "
                               f"{high[worst].round(9).tolist()}]")
    rounding = 1 + 2 * E.UNIT_ROUNDOFF["float32"]  # the image is the sum of its terms, rounded twice
    total_low = (at_old.low - own.width).sum(axis=1) / rounding
    total_high = (at_old.high + own.width).sum(axis=1) * rounding
    rgb = new["rgb"][covered]
    out = ((rgb < total_low) | (rgb > total_high)).any(axis=-1)
    if out.any():
        differences.append(f"item {key}, rgb: {int(out.sum())} pixels outside the sum of the terms' intervals")
    if (new["rgb"][~covered] != 0).any() or (old["rgb"][~covered] != 0).any():
        differences.append(f"item {key}, rgb: the background is not black")
    return differences


def _normal_change_rate(normal: np.ndarray, position: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(H, W): the largest |Δnormal| / |Δposition| to a 4-neighbour on the same object (0 where there is none)."""
    rate = np.zeros(ids.shape)
    for axis in (0, 1):
        for shift in (1, -1):
            n2, p2, i2 = (np.roll(a, shift, axis=axis) for a in (normal, position, ids))
            same = (i2 == ids) & (ids > 0)
            edge = np.zeros(ids.shape, dtype=bool)
            index = [slice(None)] * 2
            index[axis] = 0 if shift == 1 else -1
            edge[tuple(index)] = True  # np.roll wraps around: the first row or column has no such neighbour
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.linalg.norm(n2 - normal, axis=-1) / np.linalg.norm(p2 - position, axis=-1)
            rate = np.maximum(rate, np.where(same & ~edge & np.isfinite(r), r, 0.0))
    return rate
