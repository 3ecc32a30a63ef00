"""Image files: multi-channel OpenEXR (references, renders, AOVs), 8-bit sRGB PNG previews, ``.npy`` arrays.

Conventions
-----------
- Pixel arrays are ``(H, W)`` per channel, or ``(H, W, 3)`` for an RGB image, in *linear* radiance.
- EXR channels are 32-bit float (``UINT`` channels written by other tools are read as ``uint32``).
- Multi-channel AOVs follow the naming of Mitsuba 3's ``aov`` integrator: colour quantities are split into
  ``name.R``/``name.G``/``name.B``; geometric vectors (the names in :data:`VECTOR_AOVS`) into
  ``name.X``/``name.Y``/``name.Z``; two-component quantities into ``name.U``/``name.V``.
  :func:`aov` reassembles either spelling.
- Every write is atomic (:func:`harness.atomic.atomic_path`): readers never see half a file, and a failed write
  leaves an existing file untouched.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image

from harness.atomic import atomic_path
from harness.errors import UserError

#: AOV names whose three components are a geometric vector, written as ``.X/.Y/.Z`` (all others ``.R/.G/.B``).
VECTOR_AOVS = frozenset({"normal", "position", "geo_normal", "sh_normal", "dp_du", "dp_dv"})

_COMPONENT_SUFFIXES = (("R", "G", "B"), ("X", "Y", "Z"), ("U", "V"))
# The final chunk of every PNG: length 0, type IEND, CRC.
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"
# Header attributes OpenEXR manages itself; user metadata may not overwrite them.
_STANDARD_ATTRIBUTES = frozenset(
    {
        "channels",
        "compression",
        "dataWindow",
        "displayWindow",
        "lineOrder",
        "pixelAspectRatio",
        "screenWindowCenter",
        "screenWindowWidth",
        "type",
        "tiles",
        "name",
        "chunkCount",
        "version",
    }
)


def write_exr(
    path: str | os.PathLike, channels: Mapping[str, np.ndarray], *, metadata: Mapping[str, str] | None = None
) -> None:
    """Write named ``(H, W)`` channels to a ZIP-compressed (lossless) scanline EXR file, atomically.

    Parameters
    ----------
    path
        Destination ``.exr`` file.
    channels
        Channel name -> ``(H, W)`` array, all of one shape. Floating-point arrays are stored as float32
        (float64 input is rounded to float32); ``uint32`` arrays are stored as EXR ``UINT``.
    metadata
        Extra string header attributes (e.g. a scene hash, the sample count). Numbers must be formatted by the
        caller (``str`` or ``json.dumps``) because EXR's numeric attributes are 32-bit.

    Raises
    ------
    ValueError
        If ``channels`` is empty, an array is not 2-D or differs in shape, a dtype is unsupported, or
        ``metadata`` has a non-string value or a reserved key.
    """
    if not channels:
        raise ValueError("channels is empty: pass at least one name -> (H, W) array")
    pixels: dict[str, np.ndarray] = {}
    shape = None
    for name, array in channels.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"channels: channel names must be non-empty strings, got {name!r}")
        array = np.asarray(array)
        if array.ndim != 2:
            raise ValueError(f"channels[{name!r}] must be 2-D (H, W), got shape {array.shape}")
        if shape is None:
            shape = array.shape
        elif array.shape != shape:
            raise ValueError(f"channels[{name!r}] has shape {array.shape}, other channels {shape}")
        if np.issubdtype(array.dtype, np.floating):
            array = array.astype(np.float32)
        elif array.dtype != np.uint32:
            raise ValueError(f"channels[{name!r}] has dtype {array.dtype}; use a float array or uint32")
        # OpenEXR's binding reads the raw buffer: a strided view would be written scrambled.
        pixels[name] = np.ascontiguousarray(array)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in (metadata or {}).items():
        if key in _STANDARD_ATTRIBUTES:
            raise ValueError(f"metadata key {key!r} is a reserved EXR attribute; rename it")
        if not isinstance(value, str):
            raise ValueError(f"metadata[{key!r}] must be a str, got {type(value).__name__}; format it with str()")
        header[key] = value
    with atomic_path(path) as temporary:
        OpenEXR.File(header, pixels).write(str(temporary))


class _NativeOutput:
    """What native code wrote to file descriptors 1 and 2 inside :func:`_capture_native_output`."""

    text = ""

    def first_line(self) -> str:
        return next((line.strip() for line in self.text.splitlines() if line.strip()), "")


@contextlib.contextmanager
def _capture_native_output() -> Iterator[_NativeOutput]:
    """Send file descriptors 1 and 2 to a temporary file inside the block.

    OpenEXR's C++ library reports a damaged file itself, on both descriptors: up to seven lines for a truncated
    file before its exception (and on stdout, where it would corrupt ``--json`` output). Captured, the first of
    them can explain the one line the harness prints instead.
    """
    captured = _NativeOutput()
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield captured
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for descriptor in saved:
                os.close(descriptor)
            sink.seek(0)
            captured.text = sink.read().decode(errors="replace")


def _read_exr_part(path: str | os.PathLike, *, header_only: bool) -> tuple[dict, dict]:
    """The header and (unless ``header_only``) the channels of an EXR file, or UserError naming the file."""
    try:
        with _capture_native_output() as native:
            exr = OpenEXR.File(str(path), separate_channels=True, header_only=header_only)
            # A truncated file can open with a warning and no parts; asking for them is what fails.
            return exr.header(), ({} if header_only else exr.channels())
    except (RuntimeError, OSError, ValueError) as error:
        # OpenEXR's own first complaint says more than the exception (often "file has 0 parts").
        detail = native.first_line().removeprefix(f"{path}: ") or str(error)
        raise UserError(f"{path}: cannot read as OpenEXR ({detail})") from error


def read_exr(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read every channel of an EXR file.

    Parameters
    ----------
    path
        The ``.exr`` file.

    Returns
    -------
    dict of str to ndarray
        Channel name -> ``(H, W)`` array: float32 for ``HALF`` and ``FLOAT`` channels, uint32 for ``UINT``.

    Raises
    ------
    harness.errors.UserError
        If the file is missing, truncated or not an EXR file; the message names the file.
    """
    _, exr_channels = _read_exr_part(path, header_only=False)
    channels = {}
    for name, channel in exr_channels.items():
        array = channel.pixels
        channels[name] = array if array.dtype == np.uint32 else array.astype(np.float32, copy=False)
    return channels


def read_exr_metadata(path: str | os.PathLike) -> dict[str, str]:
    """Read the string header attributes of an EXR file other than OpenEXR's own (see :func:`write_exr`).

    Raises
    ------
    harness.errors.UserError
        If the file cannot be read; the message names the file.
    """
    header, _ = _read_exr_part(path, header_only=True)
    return {key: value for key, value in header.items() if key not in _STANDARD_ATTRIBUTES and isinstance(value, str)}


def aov(channels: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    """Reassemble one AOV from EXR channels.

    Parameters
    ----------
    channels
        Channels as returned by :func:`read_exr`.
    name
        The AOV: a channel of that exact name (returned ``(H, W)``), or the components ``name.R/.G/.B``,
        ``name.X/.Y/.Z`` or ``name.U/.V`` (returned ``(H, W, k)`` in that order).

    Raises
    ------
    KeyError
        If no channel spelling of ``name`` is present; the message lists the channels there are.
    """
    if name in channels:
        return np.asarray(channels[name])
    for suffixes in _COMPONENT_SUFFIXES:
        keys = [f"{name}.{suffix}" for suffix in suffixes]
        if all(key in channels for key in keys):
            return np.stack([np.asarray(channels[key]) for key in keys], axis=-1)
    raise KeyError(f"no AOV {name!r} among channels {sorted(channels)}")


def rgb(channels: Mapping[str, np.ndarray]) -> np.ndarray:
    """Stack the ``R``, ``G``, ``B`` channels into an ``(H, W, 3)`` array (dtype preserved).

    Raises
    ------
    ValueError
        If one of ``R``, ``G``, ``B`` is missing; the message lists the channels there are.
    """
    missing = [key for key in "RGB" if key not in channels]
    if missing:
        raise ValueError(f"channels lack {missing} for an RGB image; present: {sorted(channels)}")
    return np.stack([np.asarray(channels[key]) for key in "RGB"], axis=-1)


def split_aovs(aovs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Split ``(H, W)`` / ``(H, W, k)`` AOV arrays into EXR channels named by the module's convention.

    ``(H, W)`` and ``(H, W, 1)`` arrays keep their name; ``k = 2`` becomes ``.U/.V``; ``k = 3`` becomes
    ``.X/.Y/.Z`` for names in :data:`VECTOR_AOVS` and ``.R/.G/.B`` otherwise.

    Raises
    ------
    ValueError
        If an array is not 2-D or 3-D with 1, 2 or 3 components.
    """
    channels = {}
    for name, array in aovs.items():
        array = np.asarray(array)
        if array.ndim == 2:
            channels[name] = array
            continue
        components = array.shape[-1] if array.ndim == 3 else 0
        if components == 1:
            channels[name] = array[..., 0]
        elif components == 2:
            channels.update({f"{name}.{s}": array[..., i] for i, s in enumerate("UV")})
        elif components == 3:
            suffixes = "XYZ" if name in VECTOR_AOVS else "RGB"
            channels.update({f"{name}.{s}": array[..., i] for i, s in enumerate(suffixes)})
        else:
            raise ValueError(f"aovs[{name!r}] must be (H, W) or (H, W, k) with k in 1..3, got {array.shape}")
    return channels


def write_exr_image(
    path: str | os.PathLike,
    rgb: np.ndarray,
    aovs: Mapping[str, np.ndarray] | None = None,
    *,
    metadata: Mapping[str, str] | None = None,
) -> None:
    """Write an RGB image and its AOVs to one EXR file (channels ``R``, ``G``, ``B`` + :func:`split_aovs`).

    Parameters
    ----------
    path
        Destination ``.exr`` file.
    rgb
        ``(H, W, 3)`` linear radiance.
    aovs
        AOV name -> ``(H, W)`` or ``(H, W, k)`` array of the same ``H, W``.
    metadata
        String header attributes, as for :func:`write_exr`.

    Raises
    ------
    ValueError
        If ``rgb`` is not ``(H, W, 3)``, an AOV name collides with ``R``/``G``/``B`` or another AOV's
        channels, or :func:`write_exr` rejects the channels.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (H, W, 3), got {rgb.shape}")
    channels = {key: rgb[..., i] for i, key in enumerate("RGB")}
    for name, array in (aovs or {}).items():
        for key, value in split_aovs({name: array}).items():
            if key in channels:
                raise ValueError(f"aovs[{name!r}] would overwrite channel {key!r}; rename the AOV")
            channels[key] = value
    write_exr(path, channels, metadata=metadata)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The exact sRGB transfer function (IEC 61966-2-1) of linear values, clipped to [0, 1] first."""
    linear = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """Inverse of :func:`srgb_encode`: sRGB-encoded values in [0, 1] to linear (clipped to [0, 1] first)."""
    encoded = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(encoded <= 0.04045, encoded / 12.92, np.power((encoded + 0.055) / 1.055, 2.4))


def write_png_preview(path: str | os.PathLike, rgb_linear: np.ndarray, *, exposure: float = 0.0) -> None:
    """Write an 8-bit sRGB PNG of a linear image, atomically.

    Each value is scaled by ``2**exposure``, clipped to [0, 1], sRGB-encoded and rounded to the nearest of the
    256 levels (so 0 -> 0, 1 -> 255, 0.0031308 -> round(0.04045 * 255) = 10).

    Parameters
    ----------
    path
        Destination ``.png`` file.
    rgb_linear
        ``(H, W, 3)`` or ``(H, W)`` (grey) linear radiance.
    exposure
        Exposure adjustment in stops.

    Raises
    ------
    ValueError
        If ``rgb_linear`` has the wrong shape or non-finite values, or ``exposure`` is not finite.
    """
    image = np.asarray(rgb_linear, dtype=np.float64)
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[-1] == 3)):
        raise ValueError(f"rgb_linear must have shape (H, W, 3) or (H, W), got {image.shape}")
    if not np.isfinite(exposure):
        raise ValueError(f"exposure must be finite, got {exposure}")
    bad = np.count_nonzero(~np.isfinite(image))
    if bad:
        raise ValueError(f"rgb_linear has {bad} NaN or infinite values")
    levels = np.rint(srgb_encode(image * 2.0**exposure) * 255).astype(np.uint8)
    with atomic_path(path) as temporary:
        Image.fromarray(levels).save(temporary, format="PNG")


def _read_png(path: Path) -> np.ndarray:
    try:
        # Pillow decodes a file that lost only its trailer; a complete PNG ends with the IEND chunk.
        with open(path, "rb") as stream:
            stream.seek(max(0, path.stat().st_size - len(_PNG_END)))
            if stream.read() != _PNG_END:
                raise OSError("truncated: no IEND chunk at the end")
        with Image.open(path) as image:
            image.load()
            if image.mode.startswith("I;16"):
                encoded = np.asarray(image, dtype=np.float64) / 65535.0
                encoded = np.repeat(encoded[..., None], 3, axis=-1)
            else:
                encoded = np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
    except OSError as error:
        raise UserError(f"{path}: cannot read as PNG ({error})") from error
    return srgb_decode(encoded)


#: The first bytes of every ``.npy`` file; without them np.load takes the file for a pickle and says so.
_NPY_MAGIC = b"\x93NUMPY"


def _read_npy(path: Path) -> np.ndarray:
    try:
        with open(path, "rb") as stream:
            if stream.read(len(_NPY_MAGIC)) != _NPY_MAGIC:
                raise ValueError("not a NumPy .npy file: it does not start with the \\x93NUMPY signature")
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise UserError(f"{path}: cannot read as .npy ({error})") from error
    real = np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)  # not complex
    if array.ndim != 3 or array.shape[-1] != 3 or not real:
        raise UserError(f"{path}: expected a real-valued (H, W, 3) array, got {array.dtype} {array.shape}")
    return array.astype(np.float64)


def read_image(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read an image for comparison as linear float64 RGB, plus whatever AOVs the file carries.

    - ``.exr``: channels ``R``, ``G``, ``B``; every other channel is returned as an AOV (as :func:`read_exr`).
    - ``.png``: 8- or 16-bit sRGB, decoded to linear (alpha dropped, grey replicated); no AOVs.
    - ``.npy``: an ``(H, W, 3)`` array taken as linear, as is; no AOVs.

    Parameters
    ----------
    path
        The image file.

    Returns
    -------
    image : ndarray
        ``(H, W, 3)`` float64 linear RGB.
    aovs : dict of str to ndarray
        Channel name -> ``(H, W)`` array (empty for PNG and ``.npy``).

    Raises
    ------
    harness.errors.UserError
        For an unsupported extension, an unreadable file, or an EXR without ``R``, ``G``, ``B``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".exr":
        channels = read_exr(path)
        try:
            image = rgb(channels).astype(np.float64)
        except ValueError as error:
            raise UserError(f"{path}: {error}") from error
        return image, {name: array for name, array in channels.items() if name not in ("R", "G", "B")}
    if suffix == ".png":
        return _read_png(path), {}
    if suffix == ".npy":
        return _read_npy(path), {}
    raise UserError(f"{path}: unsupported image type {suffix!r}; use .exr, .png or .npy")
