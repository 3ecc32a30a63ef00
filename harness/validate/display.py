"""Display-referred output: a renderer that clips to a range and quantises to b bits, recognised and judged fairly.

Real renderers often write to an 8-bit framebuffer: every value above 1 becomes 1 and every value a multiple of
1/255. Judged against the linear reference, such a renderer "fails in the highlight" although its shading is
right. :func:`detect_display` recognises both from the image alone, against the reference:

- a *ceiling*: at least :data:`CEILING_MIN_SHARE` of the covered pixels (and :data:`CEILING_MIN_PIXELS`) hold
  exactly the image's maximum in some channel where our rasterizer's image of the same method exceeds it, and
  the image holds it at :data:`CEILING_HOLD_SHARE` of all the values ours has above it (so that a flat-shaded
  face that happens to be the brightest is not a ceiling: ours has the same plateau there), and ours differs
  by more than :data:`CEILING_MIN_SPREAD` across those pixels (a clip cuts through a range of values; a face
  that ours shades brighter than the image, flat, is one repeated value, not evidence of a ceiling);
- *quantisation*: :data:`GRID_SHARE` of the image's values lie on the grid k/(2ᵇ − 1) of the smallest b among
  :data:`GRID_BITS` (to :data:`GRID_TOLERANCE` of a step: float32 storage of k/255 is off by 1e-5 of one).

:class:`Display` then transforms the references (and our rasterizer's image) the same way, so that a correct
display-referred renderer passes, and names what it found: "clipped at 1.0 in 412 pixels where the reference
reaches 1.83; 8-bit quantised". An explicit range or bit depth (``--output-range LO,HI``, ``--bits B``) replaces
detection; a PNG is always clipped to [0, 1] and quantised to 8-bit sRGB (what the format can hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A ceiling needs this share of the covered pixels at the image's maximum where the reference is above it...
CEILING_MIN_SHARE = 0.001
#: ... and at least this many pixels (a single bright pixel at the maximum is not a ceiling).
CEILING_MIN_PIXELS = 4
#: ... and the image must sit at its maximum at this share of the values ours has above it.
CEILING_HOLD_SHARE = 0.9
#: ... and our values where the image sits at its maximum must span more than this share of it (the margin that
#: counts as "above"): one repeated value, a flat face, is no evidence of a clip.
CEILING_MIN_SPREAD = 1e-3
#: Bit depths tried for quantisation, smallest first.
GRID_BITS = (8, 10, 12, 16)
#: A value lies on the b-bit grid when within this fraction of a step of k/(2ᵇ − 1).
GRID_TOLERANCE = 1e-3
#: Share of the image's values that must lie on the grid (all but rounding accidents).
GRID_SHARE = 0.999
#: Fewer distinct non-zero values than this say nothing about a grid (a black or constant image). Each value of
#: a scene-referred image lies within GRID_TOLERANCE of a level by chance with probability 2·GRID_TOLERANCE:
#: three at once, 8e-9.
GRID_MIN_DISTINCT = 3


@dataclass(frozen=True)
class Display:
    """How the output was written: clipped to ``[low, high]`` (None: not clipped), encoded with a transfer
    ``curve``, quantised to ``bits`` (None: not quantised; levels k/(2ᵇ − 1) of the encoded value), and read
    back by the harness as sRGB codes where ``srgb`` (a PNG) or as they are (float output).

    ``curve`` None is the format's own: sRGB for sRGB codes, none for float. Real pipelines also write linear
    values as a PNG's codes (``"linear"``), sRGB-encode float output (``"srgb"``), or use a power curve
    (``"gamma"``, v^(1/``gamma``)); validate fits it (:mod:`harness.validate.methods`).
    """

    low: float | None = None
    high: float | None = None
    bits: int | None = None
    srgb: bool = False
    source: str = "detected"  # "detected", "given" (range or bits asked for) or "png"
    curve: str | None = None
    gamma: float | None = None

    @property
    def linear(self) -> bool:
        """Nothing to transform: the output is scene-referred."""
        return self.high is None and self.low is None and self.bits is None and self.curve is None

    @property
    def step(self) -> float:
        """One quantisation level in encoded units, 1/(2ᵇ − 1) (0 when not quantised)."""
        return 0.0 if self.bits is None else 1.0 / (2**self.bits - 1)

    def encode(self, rgb: np.ndarray) -> np.ndarray:
        """Clipped linear values to what the renderer stored, before quantisation."""
        from harness.imageio import srgb_encode

        curve = self.curve or ("srgb" if self.srgb else "linear")
        if curve == "srgb":
            return srgb_encode(rgb)
        if curve == "gamma":
            return np.power(np.maximum(rgb, 0.0), 1.0 / self.gamma)
        return rgb

    def decode(self, stored: np.ndarray) -> np.ndarray:
        """What the harness reads from stored values: sRGB codes decoded, float values as they are."""
        from harness.imageio import srgb_decode

        return srgb_decode(stored) if self.srgb else stored

    def apply(self, rgb: np.ndarray) -> np.ndarray:
        """``rgb`` as this display would have written it and the harness read it: clipped, encoded,
        quantised, decoded."""
        out = np.asarray(rgb, dtype=np.float64)
        if self.low is not None or self.high is not None:
            out = np.clip(out, self.low if self.low is not None else -np.inf,
                          self.high if self.high is not None else np.inf)
        stored = self.encode(np.clip(out, 0.0, 1.0) if self.srgb else out)
        if self.bits is not None:
            levels = 2**self.bits - 1
            stored = np.round(stored * levels) / levels
        return self.decode(stored)

    def stored(self, image: np.ndarray) -> np.ndarray:
        """The values the renderer stored, from the image the harness read (sRGB codes re-encoded)."""
        from harness.imageio import srgb_encode

        return srgb_encode(image) if self.srgb else np.asarray(image, dtype=np.float64)

    def curve_words(self) -> str | None:
        """The transfer curve in words where it is not the format's own."""
        if self.curve is None:
            return None
        if self.curve == "gamma":
            return f"encoded with a power curve γ = {self.gamma:.2g}"
        return "linear codes (no sRGB encoding)" if self.curve == "linear" else "sRGB-encoded float"

    def clipped(self, reference_rgb: np.ndarray) -> np.ndarray:
        """(H, W) pixels whose reference lies outside the range in some channel (empty when not clipped)."""
        ref = np.asarray(reference_rgb, dtype=np.float64)
        mask = np.zeros(ref.shape[:2], dtype=bool)
        if self.high is not None:
            mask |= (ref > self.high).any(axis=-1)
        if self.low is not None:
            mask |= (ref < self.low).any(axis=-1)
        return mask

    def describe(self, reference_rgb: np.ndarray) -> str | None:
        """The finding in words, or None for scene-referred output."""
        if self.linear:
            return None
        parts = []
        if self.high is not None:
            count = int(self.clipped(reference_rgb).sum())
            peak = float(np.max(reference_rgb))
            if count:
                parts.append(f"clipped at {self.high:.3g} in {count} pixels where the reference reaches {peak:.3g}")
        if self.curve is not None:
            parts.append(self.curve_words())
        if self.bits is not None:
            parts.append(f"{self.bits}-bit {'sRGB-' if self.srgb and self.curve is None else ''}quantised")
        if not parts:
            return None
        prefix = {"detected": "display-referred output", "given": "display-referred output as asked",
                  "png": "PNG output"}[self.source]
        return f"{prefix}: " + "; ".join(parts)


def on_grid(values: np.ndarray, bits: int) -> float:
    """The share of ``values`` in [0, 1] that lie on the grid k/(2ᵇ − 1) (:data:`GRID_TOLERANCE` of a step)."""
    levels = 2**bits - 1
    scaled = np.asarray(values, dtype=np.float64).ravel() * levels
    inside = (scaled >= -GRID_TOLERANCE) & (scaled <= levels + GRID_TOLERANCE)
    near = np.abs(scaled - np.round(scaled)) <= GRID_TOLERANCE
    return float(np.mean(inside & near)) if scaled.size else 0.0


def detect_quantisation(image: np.ndarray) -> int | None:
    """The smallest b of :data:`GRID_BITS` on whose grid the image lies, or None."""
    values = np.asarray(image, dtype=np.float64)
    if np.unique(values[values != 0]).size < GRID_MIN_DISTINCT:
        return None
    return next((bits for bits in GRID_BITS if on_grid(values, bits) >= GRID_SHARE), None)


def detect_ceiling(image: np.ndarray, expected: np.ndarray, covered: np.ndarray) -> float | None:
    """The value the image is clipped at, or None (module docstring); ``expected`` is our image of the same
    method (scene-referred)."""
    image = np.asarray(image, dtype=np.float64)
    expected = np.asarray(expected, dtype=np.float64)
    if not covered.any():
        return None
    top = float(image[covered].max())
    if not top > 0:
        return None
    above = (expected > top * (1 + 1e-3)) & covered[..., None]
    at_top = np.abs(image - top) <= 4e-7 * top  # "exactly" the maximum, up to float32 storage of it
    clipped = (at_top & above).any(axis=-1)
    pixels = int(clipped.sum())
    if pixels < CEILING_MIN_PIXELS or pixels < CEILING_MIN_SHARE * covered.sum():
        return None
    if (at_top & above).sum() < CEILING_HOLD_SHARE * above.sum():
        return None
    ours_there = expected.max(axis=-1)[clipped]
    if ours_there.max() - ours_there.min() <= CEILING_MIN_SPREAD * top:
        return None
    return 1.0 if abs(top - 1.0) <= 1e-6 else top


def given_display(output_range: tuple[float, float] | None = None, bits: int | None = None) -> Display | None:
    """The :class:`Display` a caller states (``--output-range``, ``--bits``), or None to detect it per image.

    b linear bits alone hold [0, 1]. Raises :class:`harness.errors.ParameterError` for a range that is not
    LO < HI (finite) or a bit depth outside 1 … 32.
    """
    from harness.errors import ParameterError

    if output_range is not None:
        low, high = (float(x) for x in output_range)
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise ParameterError("output_range", f"must be two finite numbers LO < HI, got {low:g},{high:g}")
    if bits is not None and not (isinstance(bits, int) and 1 <= bits <= 32):
        raise ParameterError("bits", f"must be an integer from 1 to 32, got {bits!r}")
    if output_range is None and bits is None:
        return None
    low, high = output_range if output_range is not None else (0.0, 1.0)
    return Display(float(low), float(high), bits, source="given")


def display_for(image: np.ndarray, expected: np.ndarray, covered: np.ndarray, *, png: bool = False) -> Display:
    """The :class:`Display` to judge ``image`` with: PNG's, or the one detected (against ``expected``, our
    rasterizer's image of the same method, on the ``covered`` pixels)."""
    if png:
        return Display(0.0, 1.0, 8, srgb=True, source="png")
    found_bits = detect_quantisation(image)
    if found_bits is not None:  # the grid k/(2ᵇ − 1) holds [0, 1] only
        return Display(0.0, 1.0, found_bits)
    ceiling = detect_ceiling(image, expected, covered)
    return Display(None, ceiling) if ceiling is not None else Display()
