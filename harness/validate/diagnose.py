"""What went wrong beyond the numbers: a reflected image, and where a failing image differs from ours."""

from __future__ import annotations

import numpy as np

from harness.validate.references import Reference

#: A flipped or mirrored image is named as such when flipping it back at least halves its difference from
#: ours: a shading mistake is not halved by a reflection, and a scene symmetric under the reflection
#: changes too little for the rule to fire.
ORIENTATION_GAIN = 0.5


#: Orientation name -> the reflection that undoes it (applied to an (H, W, 3) image).
ORIENTATIONS = {
    "mirrored left-right": lambda image: image[:, ::-1],
    "upside down": lambda image: image[::-1],
    "rotated by 180° (upside down and mirrored)": lambda image: image[::-1, ::-1],
}


#: A failure is located in a region when at least this share of the squared difference from ours lies there.
LOCATE_SHARE = 0.5


#: The specular lobe of the reference: pixels whose specular term is at least this fraction of its peak
#: (where a wrong ks, n or reflection vector shows first).
LOBE_FRACTION = 0.01

IN_HIGHLIGHT = "in the highlight (the specular term: ks, n, R = 2(N·L)N − L, V)"
AT_SELF_OCCLUSION = "at the self-occlusion edges (coverage where an object hides part of itself)"
AT_SILHOUETTES = "at the silhouettes (coverage: framing, pixel centres, near plane)"
ON_BACKGROUND = "on the background (it must be black; or the geometry is misplaced)"
ACROSS_SHADING = "across the shading (ambient / diffuse terms, normals, lights)"
#: Each place :func:`locate` names -> the standard mask (:func:`harness.metrics.standard_masks`) of its pixels,
#: or of the nearest: the highlight mask for the specular lobe, the interior for the shading.
LOCATION_MASKS = {IN_HIGHLIGHT: "highlight", AT_SELF_OCCLUSION: "self_occlusion_band",
                  AT_SILHOUETTES: "silhouette_band", ON_BACKGROUND: "background", ACROSS_SHADING: "interior"}


def rms(values: np.ndarray, mask: np.ndarray | None = None) -> float:
    selected = values if mask is None else values[mask]
    return float(np.sqrt(np.mean(np.square(selected, dtype=np.float64))))


def _luminance(image: np.ndarray) -> np.ndarray:
    from harness.metrics._core import luminance

    return luminance(image)


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return rms(np.asarray(a, dtype=np.float64) - b)


def orientation(image: np.ndarray, ours: np.ndarray, floor: float) -> str | None:
    """The name of the reflection (:data:`ORIENTATIONS`) the image suffers from, or None.

    It is the reflection that, undone, brings the image closest to ours, provided that this at least halves
    the difference (:data:`ORIENTATION_GAIN`) and gains more than ``floor`` (a display's rounding).
    """
    as_is = _rmse(image, ours)
    name, best = min(((n, _rmse(undo(image), ours)) for n, undo in ORIENTATIONS.items()), key=lambda t: t[1])
    return name if best <= ORIENTATION_GAIN * as_is and as_is - best > floor else None


def locate(image: np.ndarray, ours: np.ndarray, reference: Reference, floor: float = 0.0) -> str | None:
    """Where the image differs from ours: the region holding :data:`LOCATE_SHARE` of the squared difference.

    Regions: the reference's specular lobe (specular term >= :data:`LOBE_FRACTION` of its peak), the
    self-occlusion and silhouette bands, the background; otherwise the difference is spread over the shading.
    None when the image is no further from ours than ``floor`` (RMS), so that there is nothing to locate.
    """
    from harness.imageio import aov

    if _rmse(image, ours) <= floor:
        return None
    squared = (_luminance(image) - _luminance(ours)) ** 2
    total = squared.sum()
    regions = {}
    try:
        specular = _luminance(aov(reference.aovs, "specular"))
        if specular.max() > 0:
            regions[IN_HIGHLIGHT] = specular >= LOBE_FRACTION * specular.max()
    except KeyError:
        pass
    masks = reference.masks
    if "self_occlusion_band" in masks and masks["self_occlusion_band"].any():
        regions[AT_SELF_OCCLUSION] = masks["self_occlusion_band"]
    if "silhouette_band" in masks:
        regions[AT_SILHOUETTES] = masks["silhouette_band"]
    if "background" in masks:
        regions[ON_BACKGROUND] = masks["background"]
    for name, region in regions.items():
        if squared[region].sum() >= LOCATE_SHARE * total:
            return name
    return ACROSS_SHADING
