"""Is a test image consistent with a Monte Carlo reference, given the reference's per-pixel variance?

The test
--------
Null hypothesis: at every pixel and channel the test value equals the expectation of the Monte Carlo
estimate. With ``v_true`` (and, for a noisy test image, ``v_test``) the variance *of the pixel estimate*
(the sample variance divided by the sample count, not the per-sample variance), each (pixel, channel) gets

    z = (test - true) / sqrt(v_true + v_test),

approximately standard normal by the central limit theorem (or Student-t with ``dof`` degrees of freedom when
the variance is estimated from the same ``dof + 1`` samples). Where the variance is 0 the pixel is
deterministic: ``z = 0`` if the values agree exactly and ``±inf`` otherwise.

Per pixel, the two-sided channel p-values are combined by Bonferroni, ``p = min(1, C * min_c p_c)``, which is
valid however correlated the channels are (they share light paths, so they are strongly correlated). A pixel
*exceeds* when ``p <= alpha``, i.e. when some ``|z_c|`` exceeds ``z_threshold``, the two-sided
``alpha / C`` quantile; under the null a pixel exceeds with probability at most ``alpha``.

Over the ``N`` masked pixels two summary tests look for the two ways an image can be wrong, and the verdict
combines them by Bonferroni, ``p_value = min(1, 2 * min(p_sparse, p_dense))``, so that an unbiased image is
declared inconsistent with probability at most ``alpha``:

- *sparse* (a few pixels far off, e.g. a missed highlight), by the per-pixel p-values and ``correction``:

  - ``"bonferroni"``: ``p_sparse = min(1, N * min p)``; valid under any dependence between pixels.
  - ``"fdr"``: Benjamini-Hochberg, ``p_sparse`` = Simes' ``min_k N p_(k) / k``; valid for independent or
    positively dependent pixels (a pixel filter that shares samples between neighbours correlates them
    positively).

  ``rejected`` counts the pixels that the correction rejects at level ``alpha / 2`` (they localise the error).
- *dense* (a small bias everywhere, e.g. a slightly wrong exponent): ``p_dense`` is the binomial tail
  ``P(X >= exceeding)`` for ``X ~ Binomial(N, alpha)``. Valid for independent pixels (render the reference
  with a box pixel filter) and conservative with respect to the channel correlation (a pixel exceeds with
  probability at most ``alpha``); neighbouring pixels that share samples (Gaussian or tent filters) make it
  anti-conservative.

``consistent`` is ``p_value > alpha``.
"""

from __future__ import annotations

import numpy as np

from harness.metrics._core import PixelValues, evaluate

CORRECTIONS = ("bonferroni", "fdr")


def _check_variance(variance: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    variance = np.asarray(variance, dtype=np.float64)
    if variance.ndim == 2:
        variance = variance[..., np.newaxis]
    if variance.shape != shape:
        raise ValueError(f"{name} has shape {variance.shape} but the images are {shape}")
    bad = np.count_nonzero(~np.isfinite(variance) | (variance < 0))
    if bad:
        raise ValueError(f"{name} has {bad} negative, NaN or infinite values; variances must be finite and >= 0")
    return variance


def _distribution(dof: int | None):
    # scipy.stats takes a second to import: only z_test needs it, not every compare that imports this module.
    from scipy import stats

    return stats.norm if dof is None else stats.t(dof)


def _two_sided_p(z: np.ndarray, dof: int | None) -> np.ndarray:
    distribution = _distribution(dof)
    return 2.0 * distribution.sf(np.abs(z))


def z_threshold(alpha: float, channels: int, dof: int | None = None) -> float:
    """The ``|z|`` above which a pixel with ``channels`` channels exceeds at level ``alpha`` (see module)."""
    distribution = _distribution(dof)
    return float(distribution.isf(alpha / (2 * channels)))


def _verdict(pixel_p: np.ndarray, alpha: float, correction: str, threshold: float) -> dict:
    count = pixel_p.size
    level = alpha / 2  # each of the two summary tests gets half of alpha
    if correction == "bonferroni":
        p_sparse = min(1.0, count * float(pixel_p.min()))
        rejected = int(np.count_nonzero(pixel_p <= level / count))
    else:
        ordered = np.sort(pixel_p)
        ranks = np.arange(1, count + 1)
        p_sparse = min(1.0, float((count * ordered / ranks).min()))
        below = np.nonzero(ordered <= level * ranks / count)[0]
        rejected = int(below[-1] + 1) if below.size else 0
    exceeding = int(np.count_nonzero(pixel_p <= alpha))
    from scipy import stats

    p_dense = float(stats.binom.sf(exceeding - 1, count, alpha))
    p_value = min(1.0, 2 * min(p_sparse, p_dense))
    return {
        "fraction_exceeding": exceeding / count,
        "z_threshold": threshold,
        "p_sparse": p_sparse,
        "p_dense": p_dense,
        "p_value": p_value,
        "rejected": rejected,
        "consistent": p_value > alpha,
    }


def _prepare_z_test(
    true: np.ndarray,
    test: np.ndarray,
    *,
    variance_true: np.ndarray,
    variance_test: np.ndarray | None = None,
    alpha: float = 0.01,
    correction: str = "bonferroni",
    dof: int | None = None,
) -> PixelValues:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    if correction not in CORRECTIONS:
        raise ValueError(f"correction must be one of {CORRECTIONS}, got {correction!r}")
    if dof is not None and not (isinstance(dof, int | np.integer) and dof >= 1):
        raise ValueError(f"dof must be a positive integer (samples per pixel - 1) or None, got {dof!r}")
    variance = _check_variance(variance_true, true.shape, "variance_true")
    if variance_test is not None:
        variance = variance + _check_variance(variance_test, true.shape, "variance_test")
    difference = test - true
    with np.errstate(divide="ignore", invalid="ignore"):
        z = difference / np.sqrt(variance)
    # Zero variance is a deterministic pixel: x / 0 is already +-inf, and 0 / 0 (exact agreement) means z = 0.
    z[np.isnan(z)] = 0.0
    channels = true.shape[2]
    pixel_p = np.minimum(1.0, channels * _two_sided_p(z, dof).min(axis=-1))
    threshold = z_threshold(alpha, channels, dof)
    return PixelValues(pixel_p, lambda p: _verdict(p, alpha, correction, threshold))


#: Metric name -> prepare function (see :mod:`harness.metrics._core`).
PREPARE = {"z_test": _prepare_z_test}


def z_test(
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    variance_true: np.ndarray,
    variance_test: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    alpha: float = 0.01,
    correction: str = "bonferroni",
    dof: int | None = None,
    full: bool = False,
) -> dict | tuple[dict, np.ndarray]:
    """Per-pixel z-test of a test image against a Monte Carlo reference, with a multiple-testing verdict.

    Parameters
    ----------
    image_true : ndarray
        ``(H, W)`` or ``(H, W, C)`` Monte Carlo mean image.
    image_test : ndarray
        Image of the same shape to test.
    variance_true : ndarray
        Variance of each pixel estimate of ``image_true`` (same shape), e.g. sample variance / spp.
    variance_test : ndarray, optional
        The same for ``image_test`` when it is a Monte Carlo estimate too (default: exact).
    mask : ndarray of bool, optional
        ``(H, W)`` pixels to test (default: all).
    alpha : float
        Significance level of the per-pixel test and of the verdict.
    correction : {"bonferroni", "fdr"}
        How the sparse test controls for testing ``N`` pixels (see the module docstring).
    dof : int, optional
        Degrees of freedom of the variance estimate (samples - 1) for Student-t tails; default normal.
    full : bool
        Also return the ``(H, W)`` map of per-pixel p-values.

    Returns
    -------
    dict, or (dict, ndarray)
        ``fraction_exceeding`` (fraction of masked pixels with ``p <= alpha``), ``z_threshold``,
        ``p_sparse``, ``p_dense``, ``p_value`` (their combination), ``rejected`` (pixels the correction
        rejects) and ``consistent`` (``p_value > alpha``); see the module docstring.

    Raises
    ------
    ValueError
        For invalid images, variances, mask or options, or an empty mask.
    """
    return evaluate(
        _prepare_z_test,
        image_true,
        image_test,
        mask=mask,
        full=full,
        variance_true=variance_true,
        variance_test=variance_test,
        alpha=alpha,
        correction=correction,
        dof=dof,
    )
