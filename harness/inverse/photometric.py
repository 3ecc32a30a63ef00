r"""Photometric stereo under the seed's model: per-pixel unit normals and diffuse albedo from K images.

The model
---------
Image ``k`` of K is lit by one light alone. At a pixel with unit normal ``N`` and diffuse albedo ``ρ_c``
(``kd`` of channel ``c``) the seed's model gives

    I_kc = a_c + E_kc ρ_c max(N·L_k, 0) + S_kc

with ``L_k`` the unit direction to light ``k`` (per pixel for point lights), ``E_kc = Ip·att`` the light's
intensity arriving there, ``a_c = ka·Ia`` the ambient term and ``S_kc = E_kc ks cosⁿα`` the specular
term. Where the light is in front (``N·L_k > 0``) and there is no specular term, the sample is linear in
``b_c = ρ_c N``:

    I_kc − a_c = E_kc L_k · b_c.

Each channel is solved by least squares over the samples in use (with a fourth unknown ``a_c`` when the
ambient term is estimated); ``N`` is the direction of ``Σ_c b_c`` and ``ρ_c = b_c·N``.

Samples the linear model does not describe
------------------------------------------
- **Shadowed** (attached, ``N·L <= 0``, or cast by another object): ``I − a`` at or below the shadow level
  ``max(3 σ, shadow_threshold · max_k (I_k − a))``. Such a sample says nothing about ``N`` and is not used.
- **Rejected**: the specular lobe only adds light, and a sample in attached shadow is brighter than the
  unclamped linear model fitted to the others predicts. So while more than the minimum number of samples
  are in use and the largest *studentized residual* ``t_k = r_k / sqrt(1 − h_kk)`` (``r`` the residual,
  ``h`` the hat matrix; ``t_k`` has standard deviation σ under the model) exceeds the tolerance
  ``3 σ + rel_tolerance · max_k (I_k − a)``, one sample is removed: the one with that residual, except
  when only one more than the minimum remains: then every leave-one-out fit is exact, and the sample
  removed is, among the samples brighter than the others predict, the one whose removal gives the lowest
  albedo (Coleman & Jain 1982: a highlight raises the apparent albedo). That last choice is a heuristic:
  with one spare sample, "highlight on light i" and "a different normal with a highlight on light j" can
  both explain the data exactly. Decisions use the mean over channels.

With exactly the minimum number of samples (3, or 4 with an estimated ambient term) the fit is exact and
nothing can be checked: ``redundancy`` says how many samples were left over.

Status (never silently wrong)
-----------------------------
Every pixel gets one :data:`STATUS` code; only ``ok`` pixels are ``valid``:

==================  ==============================================================================
ok                  enough samples, well conditioned, residuals within tolerance
background          outside the mask
too_few_samples     fewer usable samples than unknowns (3, or 4 with an estimated ambient term)
ill_conditioned     the unit light directions in use (and the ambient column) have a condition
                    number above ``max_condition``: nearly coplanar lights amplify image noise by
                    about that factor into the normal
inconsistent        after every rejection the remaining residuals still exceed the tolerance
==================  ==============================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.vocabulary import PHOTOMETRIC_MAX_CONDITION

#: Pixel status codes, in the order of their numeric value.
STATUS = ("ok", "background", "too_few_samples", "ill_conditioned", "inconsistent")
OK, BACKGROUND, TOO_FEW, ILL_CONDITIONED, INCONSISTENT = range(len(STATUS))

#: Default bound on the light-direction condition number (the reason is given where it is defined).
DEFAULT_MAX_CONDITION = PHOTOMETRIC_MAX_CONDITION

# Leverage 1 − h_kk below this: the sample is needed for the system's rank and cannot be tested.
_LEVERAGE_EPS = 1e-9
# Multiple of σ beyond which a residual or a shadow level is not noise (0.3 % two-sided for Gaussian noise).
_NOISE_SIGMAS = 3.0


@dataclass
class PhotometricResult:
    """Per-pixel estimates and diagnostics of :func:`photometric_stereo` (``H, W`` image, ``K`` samples).

    Attributes
    ----------
    normals : ndarray (H, W, 3)
        Unit normal estimates; NaN where none could be formed (background, too few samples).
    albedo : ndarray (H, W, C)
        Diffuse albedo ``ρ_c`` (``kd`` when ``irradiance`` is the light's ``Ip·att``); NaN where undefined.
    ambient : ndarray (H, W, C)
        The ambient term used: the one given, or the per-pixel estimate.
    residual_rms : ndarray (H, W)
        RMS residual over the samples and channels in use (0 for an exact fit).
    residuals : ndarray (K, H, W, C)
        Residual ``I − model`` of every sample, including those not used (where the model is compared
        with the clamped ``max(N·L, 0)``).
    condition : ndarray (H, W)
        Condition number of the unit light directions in use (with a column of ones when the ambient
        term is estimated); inf where they are rank deficient.
    uncertainty : ndarray (H, W)
        Predicted standard deviation of the normal's angle in degrees caused by image noise
        ``noise_sigma`` (first-order propagation through the least-squares fit; 0 when σ = 0).
    used, shadowed, rejected : ndarray (K, H, W) of bool
        Which samples were used, classed as shadowed, and rejected as outliers (specular, attached shadow).
    redundancy : ndarray (H, W) of int
        Samples in use minus unknowns (0: exact fit, nothing checked).
    status : ndarray (H, W) of uint8
        Index into :data:`STATUS`.
    """

    normals: np.ndarray
    albedo: np.ndarray
    ambient: np.ndarray
    residual_rms: np.ndarray
    residuals: np.ndarray
    condition: np.ndarray
    uncertainty: np.ndarray
    used: np.ndarray
    shadowed: np.ndarray
    rejected: np.ndarray
    redundancy: np.ndarray
    status: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """``(H, W)`` bool: pixels with status ``ok``."""
        return self.status == OK

    def status_counts(self) -> dict[str, int]:
        """Number of pixels per status name."""
        return {name: int(np.count_nonzero(self.status == code)) for code, name in enumerate(STATUS)}


def _unit_directions(to_light, count: int, shape: tuple[int, int]) -> np.ndarray:
    """(K, 3) or (K, H, W, 3) directions as unit (K, H, W, 3); per-pixel maps may hold zeros (no direction)."""
    directions = np.asarray(to_light, dtype=np.float64)
    per_light = directions.shape == (count, 3)
    if per_light:
        directions = np.broadcast_to(directions[:, None, None, :], (count, *shape, 3))
    if directions.shape != (count, *shape, 3):
        raise ValueError(f"to_light: expected shape ({count}, 3) or ({count}, {shape[0]}, {shape[1]}, 3) for "
                         f"{count} images of {shape[1]}x{shape[0]}, got {directions.shape}")
    length = np.linalg.norm(directions, axis=-1, keepdims=True)
    if not np.all(np.isfinite(length)) or (per_light and np.any(length == 0)):
        raise ValueError("to_light: every direction must be finite and non-zero")
    return directions / np.where(length > 0, length, 1.0)


def _per_sample(value, name: str, count: int, shape: tuple[int, int], channels: int) -> np.ndarray:
    """Broadcast a scalar, (K,), (K, C), (K, H, W) or (K, H, W, C) array to (K, H, W, C)."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 1 and array.shape[0] == count:
        array = array[:, None, None, None]
    elif array.shape == (count, channels):
        array = array[:, None, None, :]
    elif array.shape == (count, *shape):
        array = array[..., None]
    try:
        out = np.broadcast_to(array, (count, *shape, channels))
    except ValueError:
        raise ValueError(f"{name}: cannot broadcast shape {array.shape} to ({count}, {shape[0]}, {shape[1]}, "
                         f"{channels}); give a number, ({count},), ({count}, {channels}) or a per-pixel "
                         "array") from None
    if not np.all(np.isfinite(out)) or np.any(out < 0):
        raise ValueError(f"{name}: values must be finite and >= 0")
    return out


def _per_pixel(value, name: str, shape: tuple[int, int], channels: int) -> np.ndarray:
    """Broadcast a scalar, (C,), (H, W) or (H, W, C) array to (H, W, C)."""
    array = np.asarray(value, dtype=np.float64)
    if array.shape == shape:
        array = array[..., None]
    try:
        out = np.broadcast_to(array, (*shape, channels))
    except ValueError:
        raise ValueError(f"{name}: cannot broadcast shape {array.shape} to ({shape[0]}, {shape[1]}, "
                         f"{channels}); give a number, ({channels},) or a per-pixel array, or 'estimate'") \
            from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: values must be finite")
    return out


def _check_options(noise_sigma, shadow_threshold, rel_tolerance, max_condition) -> None:
    checks = (("noise_sigma", noise_sigma, 0.0 <= noise_sigma < np.inf, "a finite number >= 0"),
              ("shadow_threshold", shadow_threshold, 0.0 <= shadow_threshold < 1.0, "in [0, 1)"),
              ("rel_tolerance", rel_tolerance, 0.0 <= rel_tolerance < np.inf, "a finite number >= 0"),
              ("max_condition", max_condition, 1.0 <= max_condition, "a number >= 1 (or inf)"))
    for name, value, ok, allowed in checks:
        if not ok:
            raise ValueError(f"{name}: must be {allowed}, got {value}")


def _solve(design: np.ndarray, values: np.ndarray, use: np.ndarray):
    """Least squares per pixel and channel over the samples in ``use``.

    ``design`` (P, C, K, d), ``values`` (P, C, K), ``use`` (P, K). Returns the solution (P, C, d), the
    residuals of every sample (P, C, K), the leverages ``h_kk`` (P, C, K) and the inverse normal matrix
    (P, C, d, d), i.e. the solution's covariance for unit noise. Rank-deficient systems get the
    minimum-norm solution (pseudo-inverse).
    """
    weight = use[:, None, :, None].astype(np.float64)
    weighted = design * weight
    gram = np.einsum("pckd,pcke->pcde", weighted, design)
    inverse = np.linalg.pinv(gram, hermitian=True)
    solution = np.einsum("pcde,pcke,pck->pcd", inverse, weighted, values)
    residuals = values - np.einsum("pckd,pcd->pck", design, solution)
    leverage = np.einsum("pckd,pcde,pcke->pck", design, inverse, design) * use[:, None, :]
    return solution, residuals, leverage, inverse


def _condition(directions: np.ndarray, use: np.ndarray, estimate_ambient: bool) -> np.ndarray:
    """Condition number of the unit directions in use (P, K, 3), with a ones column if estimating ambient."""
    rows = directions
    if estimate_ambient:
        rows = np.concatenate([rows, np.ones((*rows.shape[:2], 1))], axis=-1)
    singular = np.linalg.svd(rows * use[..., None], compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(singular[:, -1] > 0, singular[:, 0] / np.where(singular[:, -1] > 0, singular[:, -1], 1),
                        np.inf)


def _lowest_albedo_drop(design, values, use, unknowns: int, fallback: np.ndarray) -> np.ndarray:
    """Per pixel, the sample to reject when only one more than the unknowns is in use.

    Every leave-one-out fit is then exact, so residuals cannot tell the samples apart. Candidates are the
    samples brighter than the fit to the others predicts (a highlight only adds light); among them, the
    one whose removal gives the lowest albedo ``|Σ_c b_c|`` (Coleman & Jain 1982: including a highlight
    raises the apparent albedo). This is a heuristic: one spare sample cannot prove which light carried
    the highlight (the pixel keeps ``redundancy = 0``). ``fallback`` where no sample is a candidate.
    """
    best = np.full(use.shape[0], np.inf)
    choice = fallback.copy()
    for k in range(use.shape[1]):
        without = use.copy()
        without[:, k] = False
        solution, _, _, _ = _solve(design, values, without)
        excess = (values[:, :, k] - np.einsum("pcd,pcd->pc", design[:, :, k], solution)).mean(axis=1)
        albedo = np.linalg.norm(solution[..., :3].sum(axis=1), axis=-1)
        better = use[:, k] & (without.sum(axis=1) >= unknowns) & (excess > 0) & (albedo < best)
        best[better], choice[better] = albedo[better], k
    return choice


def _robust_fit(design, values, lit, tolerance, unknowns: int, max_rejections: int):
    """Fit, then reject one sample per pixel while the largest studentized residual exceeds ``tolerance``.

    The sample rejected is the one with that largest residual, except for the last rejection possible
    (one sample more than the unknowns), which goes to :func:`_lowest_albedo_drop`.
    Returns (solution, residuals, use, rejected, inverse) as :func:`_solve`; ``use`` and ``rejected`` are
    (P, K).
    """
    use = lit.copy()
    rejected = np.zeros_like(lit)
    pixels = np.arange(use.shape[0])
    for _ in range(max_rejections):
        _, residuals, leverage, _ = _solve(design, values, use)
        room = 1.0 - leverage
        testable = use & np.all(room > _LEVERAGE_EPS, axis=1)
        studentized = (residuals / np.sqrt(np.maximum(room, _LEVERAGE_EPS))).mean(axis=1)
        studentized = np.where(testable, studentized, -np.inf)
        worst = np.argmax(studentized, axis=1)
        in_use = use.sum(axis=1)
        drop = (studentized[pixels, worst] > tolerance) & (in_use > unknowns)
        if not drop.any():
            break
        last = drop & (in_use == unknowns + 1)
        if last.any():
            worst[last] = _lowest_albedo_drop(design[last], values[last], use[last], unknowns, worst[last])
        use[pixels[drop], worst[drop]] = False
        rejected[pixels[drop], worst[drop]] = True
    solution, residuals, _, inverse = _solve(design, values, use)
    return solution, residuals, use, rejected, inverse


def photometric_stereo(
    images,
    to_light,
    irradiance=1.0,
    *,
    ambient=0.0,
    mask=None,
    noise_sigma: float = 0.0,
    shadow_threshold: float = 0.02,
    rel_tolerance: float = 0.01,
    max_condition: float = DEFAULT_MAX_CONDITION,
    max_rejections: int | None = None,
) -> PhotometricResult:
    """Estimate a unit normal and the diffuse albedo per pixel from K >= 3 images lit one light at a time.

    Parameters
    ----------
    images : array_like (K, H, W, C) or (K, H, W)
        Linear images, image ``k`` lit by light ``k`` alone (same camera, same scene).
    to_light : array_like (K, 3) or (K, H, W, 3)
        Direction from the surface to each light (any length; normalized here). Per pixel for point lights,
        where a zero vector means "no direction" (the sample then carries no information).
    irradiance : float or array_like
        ``E_kc``, the light's intensity arriving at the surface (``Ip·att``): a number, (K,), (K, C),
        (K, H, W) or (K, H, W, C). With the scene's intensities the albedo is ``kd``.
    ambient : float, array_like or "estimate"
        The ambient term ``ka·Ia`` to subtract: a number, (C,), (H, W) or (H, W, C); or ``"estimate"``
        for a per-pixel, per-channel unknown (needs 4 usable samples instead of 3).
    mask : array_like (H, W) of bool, optional
        Pixels to solve (e.g. ``object_id > 0``); default: pixels where some sample is above the ambient.
    noise_sigma : float
        Standard deviation of the image noise, if known; sets the noise floor of the shadow level and
        of the residual tolerance (3 σ each).
    shadow_threshold : float
        Shadow level relative to the pixel's brightest sample, in [0, 1).
    rel_tolerance : float
        Residual tolerance relative to the pixel's brightest sample (model and rounding error).
    max_condition : float
        Pixels whose light directions in use have a larger condition number are ``ill_conditioned``.
    max_rejections : int, optional
        Most samples rejected per pixel; default: as many as leave the minimum in use. 0 gives plain
        least squares over the unshadowed samples.

    Returns
    -------
    PhotometricResult

    Raises
    ------
    ValueError
        Naming the parameter, for inconsistent shapes, fewer than 3 images, non-finite values, a zero
        light direction or an option out of range.
    """
    stack = np.asarray(images, dtype=np.float64)
    if stack.ndim == 3:
        stack = stack[..., None]
    if stack.ndim != 4:
        raise ValueError(f"images: expected (K, H, W, C) or (K, H, W), got shape {stack.shape}")
    count, height, width, channels = stack.shape
    shape = (height, width)
    if count < 3:
        raise ValueError(f"images: photometric stereo needs at least 3 images (one per light), got {count}")
    if not np.all(np.isfinite(stack)):
        raise ValueError("images: contain NaN or infinite values")
    _check_options(noise_sigma, shadow_threshold, rel_tolerance, max_condition)
    estimate_ambient = isinstance(ambient, str)
    if estimate_ambient and ambient != "estimate":
        raise ValueError(f"ambient: must be a number, an array or 'estimate', got {ambient!r}")
    unknowns = 4 if estimate_ambient else 3
    if count < unknowns:
        raise ValueError(f"ambient: 'estimate' makes the ambient term a fourth unknown, which needs at least 4 "
                         f"images, got {count}")
    if max_rejections is None:
        max_rejections = count - unknowns
    if max_rejections < 0:
        raise ValueError(f"max_rejections: must be >= 0, got {max_rejections}")
    directions = _unit_directions(to_light, count, shape)
    energy = _per_sample(irradiance, "irradiance", count, shape, channels)
    given_ambient = np.zeros((*shape, channels)) if estimate_ambient else \
        _per_pixel(ambient, "ambient", shape, channels)
    if mask is None:
        mask = np.any(stack - given_ambient[None] > 0, axis=(0, -1))
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != shape:
        raise ValueError(f"mask: expected shape {shape}, got {mask.shape}")

    # Pixels first: (P, K, ...) for the P pixels in the mask; channels as (P, C, K).
    pixel_directions = np.moveaxis(directions[:, mask], 0, 1)
    pixel_energy = np.moveaxis(energy[:, mask], 0, 1).transpose(0, 2, 1)
    measured = np.moveaxis(stack[:, mask], 0, 1).transpose(0, 2, 1)
    design = pixel_energy[..., None] * pixel_directions[:, None, :, :]
    if estimate_ambient:
        design = np.concatenate([design, np.ones((*design.shape[:3], 1))], axis=-1)

    def shadow_and_tolerance(ambient_now):
        excess = measured - ambient_now[..., None]
        brightest = excess.max(axis=2)
        level = np.maximum(_NOISE_SIGMAS * noise_sigma, shadow_threshold * brightest)
        lit = excess.mean(axis=1) > level.mean(axis=1)[:, None]
        tolerance = (_NOISE_SIGMAS * noise_sigma + rel_tolerance * brightest).mean(axis=1)
        return excess, lit, tolerance

    if estimate_ambient:
        # The ambient level is unknown until fitted: first fit every sample (attached shadows show up as
        # positive outliers and are rejected), then classify shadows against that estimate and refit.
        _, _, tolerance = shadow_and_tolerance(measured.min(axis=2))
        everything = np.ones((measured.shape[0], count), dtype=bool)
        first, _, _, _, _ = _robust_fit(design, measured, everything, tolerance, unknowns, max_rejections)
        pixel_ambient = first[..., 3]
        _, lit, tolerance = shadow_and_tolerance(pixel_ambient)
        values = measured
    else:
        pixel_ambient = given_ambient[mask]
        values, lit, tolerance = shadow_and_tolerance(pixel_ambient)
    solution, _, use, rejected, inverse = _robust_fit(design, values, lit, tolerance, unknowns, max_rejections)
    if estimate_ambient:
        pixel_ambient = solution[..., 3]

    direction_sum = solution[..., :3].sum(axis=1)
    length = np.linalg.norm(direction_sum, axis=-1)
    count_used = use.sum(axis=1)
    formed = (count_used >= unknowns) & (length > 0)
    normal = np.where(formed[:, None], direction_sum / np.where(length > 0, length, 1)[:, None], np.nan)
    albedo = np.einsum("pcd,pd->pc", solution[..., :3], normal)
    # Residuals of every sample against the clamped model, so unused samples can be inspected too.
    shading = np.maximum(np.einsum("pkd,pd->pk", pixel_directions, normal), 0.0)
    model = pixel_ambient[..., None] + pixel_energy * albedo[..., None] * shading[:, None, :]
    residuals = measured - model
    used_residuals = np.where(use[:, None, :], residuals, 0.0)
    rms = np.sqrt((used_residuals**2).sum(axis=(1, 2)) / np.maximum(count_used * channels, 1))
    worst_residual = np.abs(used_residuals.mean(axis=1)).max(axis=1)
    condition = _condition(pixel_directions, use, estimate_ambient)
    # Noise σ in every sample gives Σ_c b_c the covariance σ² Σ_c M_c⁻¹ (its 3x3 block); the part across
    # the normal, divided by |Σ_c b_c|, is the angle's standard deviation (first order).
    covariance = noise_sigma**2 * inverse[..., :3, :3].sum(axis=1)
    across = np.eye(3) - np.einsum("pi,pj->pij", np.nan_to_num(normal), np.nan_to_num(normal))
    spread = np.einsum("pij,pjk,pki->p", across, covariance, across)
    uncertainty = np.where(formed, np.degrees(np.sqrt(np.maximum(spread, 0)) / np.where(length > 0, length, 1)),
                           np.nan)

    status = np.full(use.shape[0], OK, dtype=np.uint8)
    status[worst_residual > tolerance] = INCONSISTENT
    status[condition > max_condition] = ILL_CONDITIONED
    status[~formed] = TOO_FEW

    def image(values_p, fill, dtype=np.float64):
        """Scatter per-pixel values (P, ...) into an (H, W, ...) image filled with ``fill``."""
        out = np.full((*shape, *values_p.shape[1:]), fill, dtype=dtype)
        out[mask] = values_p
        return out

    def samples(values_pk, fill, dtype=np.float64):
        """(P, K) -> (K, H, W) and (P, C, K) -> (K, H, W, C)."""
        if values_pk.ndim == 3:
            return np.moveaxis(image(values_pk.transpose(0, 2, 1), fill, dtype), 2, 0)
        return np.moveaxis(image(values_pk, fill, dtype), -1, 0)

    return PhotometricResult(
        normals=image(normal, np.nan),
        albedo=image(albedo, np.nan),
        ambient=image(pixel_ambient, 0.0) if estimate_ambient else np.array(given_ambient),
        residual_rms=image(rms, 0.0),
        residuals=samples(residuals, 0.0),
        condition=image(condition, np.nan),
        uncertainty=image(uncertainty, np.nan),
        used=samples(use, False, bool),
        shadowed=samples(~lit, False, bool),
        rejected=samples(rejected, False, bool),
        redundancy=image(count_used - unknowns, 0, dtype=np.int64),
        status=image(status, BACKGROUND, dtype=np.uint8),
    )


def angular_error_deg(estimate, truth) -> np.ndarray:
    """Angle in degrees between two normal maps ``(..., 3)``, NaN where either is NaN or zero.

    Computed as ``atan2(|a × b|, a·b)``, accurate for tiny angles (``acos`` of a dot product is not).
    """
    a = np.asarray(estimate, dtype=np.float64)
    b = np.asarray(truth, dtype=np.float64)
    if a.shape != b.shape or a.shape[-1] != 3:
        raise ValueError(f"estimate, truth: expected two (..., 3) arrays of one shape, got {a.shape} and {b.shape}")
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.einsum("...i,...i->...", a, b)
    defined = (np.linalg.norm(a, axis=-1) > 0) & (np.linalg.norm(b, axis=-1) > 0)
    with np.errstate(invalid="ignore"):
        return np.where(defined, np.degrees(np.arctan2(cross, dot)), np.nan)


def error_stats(errors_deg, where=None) -> dict[str, float]:
    """Mean, median, 95th percentile and maximum of angular errors (degrees) where finite (and ``where``).

    Returns NaN statistics and ``count = 0`` for an empty selection.
    """
    errors = np.asarray(errors_deg, dtype=np.float64)
    select = np.isfinite(errors) if where is None else np.isfinite(errors) & np.asarray(where, dtype=bool)
    values = errors[select]
    if values.size == 0:
        return {"mean": float("nan"), "median": float("nan"), "p95": float("nan"), "max": float("nan"), "count": 0}
    return {"mean": float(values.mean()), "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)), "max": float(values.max()), "count": int(values.size)}
