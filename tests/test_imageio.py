"""EXR/PNG/.npy I/O: bit-exact round trips, AOV channel naming, atomic writes, sRGB encoding, clear errors."""

import os
import stat

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from PIL import Image

from harness import imageio
from harness.errors import UserError


def _float32_with_edge_values(shape, seed):
    values = np.random.default_rng(seed).standard_normal(shape).astype(np.float32) * 100
    # Values a lossy path would alter: negative zero, a subnormal, the largest float32, exact 1/3 rounding.
    values.flat[:4] = [-0.0, np.float32(1e-45), np.finfo(np.float32).max, np.float32(1) / np.float32(3)]
    return values


def test_exr_round_trip_is_bit_exact_for_float32_with_aov_channel_names(tmp_path):
    names = ["R", "G", "B", "depth", "normal.X", "normal.Y", "normal.Z", "object_id", "diffuse.R"]
    channels = {name: _float32_with_edge_values((5, 7), seed) for seed, name in enumerate(names)}
    path = tmp_path / "image.exr"
    imageio.write_exr(path, channels)
    read = imageio.read_exr(path)
    assert set(read) == set(names)
    for name in names:
        assert read[name].dtype == np.float32
        assert_array_equal(read[name].view(np.uint32), channels[name].view(np.uint32))


def test_uint32_channel_round_trips_as_uint32(tmp_path):
    ids = np.arange(12, dtype=np.uint32).reshape(3, 4) * 1_000_003
    imageio.write_exr(tmp_path / "ids.exr", {"object_id": ids})
    read = imageio.read_exr(tmp_path / "ids.exr")["object_id"]
    assert read.dtype == np.uint32
    assert_array_equal(read, ids)


def test_write_exr_of_strided_view_stores_the_viewed_pixels(tmp_path):
    # uint32 is stored without a conversion copy, so the view's strides reach OpenEXR's buffer reader.
    base = np.arange(40, dtype=np.uint32).reshape(4, 10)
    view = base[:, ::2]
    imageio.write_exr(tmp_path / "view.exr", {"Y": view})
    assert_array_equal(imageio.read_exr(tmp_path / "view.exr")["Y"], view)


def test_exr_metadata_round_trips_as_strings(tmp_path):
    metadata = {"scene_hash": "9f2c", "spp": "1024", "note": "Phong, n = 32"}
    imageio.write_exr(tmp_path / "m.exr", {"Y": np.zeros((2, 2), np.float32)}, metadata=metadata)
    assert imageio.read_exr_metadata(tmp_path / "m.exr") == metadata


@pytest.mark.parametrize(
    ("metadata", "message"),
    [({"spp": 64}, r"metadata\['spp'\] must be a str"), ({"compression": "none"}, "reserved")],
)
def test_write_exr_rejects_bad_metadata(tmp_path, metadata, message):
    with pytest.raises(ValueError, match=message):
        imageio.write_exr(tmp_path / "m.exr", {"Y": np.zeros((2, 2), np.float32)}, metadata=metadata)


@pytest.mark.parametrize(
    ("channels", "message"),
    [
        ({}, "channels is empty"),
        ({"R": np.zeros((2, 2, 3), np.float32)}, "must be 2-D"),
        ({"R": np.zeros((2, 2), np.float32), "G": np.zeros((2, 3), np.float32)}, "has shape"),
        ({"R": np.zeros((2, 2), np.int16)}, "dtype int16"),
    ],
)
def test_write_exr_rejects_malformed_channels(tmp_path, channels, message):
    with pytest.raises(ValueError, match=message):
        imageio.write_exr(tmp_path / "bad.exr", channels)


def test_write_exr_image_splits_colour_aovs_into_rgb_and_vector_aovs_into_xyz(tmp_path):
    rng = np.random.default_rng(1)
    image = rng.random((3, 4, 3)).astype(np.float32)
    aovs = {
        "diffuse": rng.random((3, 4, 3)).astype(np.float32),
        "normal": rng.random((3, 4, 3)).astype(np.float32),
        "uv": rng.random((3, 4, 2)).astype(np.float32),
        "depth": rng.random((3, 4)).astype(np.float32),
    }
    imageio.write_exr_image(tmp_path / "aov.exr", image, aovs)
    channels = imageio.read_exr(tmp_path / "aov.exr")
    expected = {"R", "G", "B", "depth", "uv.U", "uv.V"}
    expected |= {f"diffuse.{c}" for c in "RGB"} | {f"normal.{c}" for c in "XYZ"}
    assert set(channels) == expected
    assert_array_equal(imageio.rgb(channels), image)
    for name, array in aovs.items():
        assert_array_equal(imageio.aov(channels, name), array)


def test_write_exr_image_rejects_aov_that_would_overwrite_rgb(tmp_path):
    with pytest.raises(ValueError, match="overwrite channel 'R'"):
        imageio.write_exr_image(tmp_path / "x.exr", np.zeros((2, 2, 3)), {"R": np.zeros((2, 2))})


def test_aov_and_rgb_name_the_missing_channels():
    channels = {"R": np.zeros((1, 1)), "depth": np.zeros((1, 1))}
    with pytest.raises(KeyError, match="no AOV 'normal'"):
        imageio.aov(channels, "normal")
    with pytest.raises(ValueError, match=r"\['G', 'B'\]"):
        imageio.rgb(channels)


def _temporaries(directory):
    return [p.name for p in directory.iterdir() if p.name.endswith(".tmp")]


def test_atomic_write_leaves_only_the_destination_with_default_permissions(tmp_path):
    imageio.write_exr(tmp_path / "a.exr", {"Y": np.ones((2, 2), np.float32)})
    imageio.write_png_preview(tmp_path / "a.png", np.ones((2, 2, 3)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr", "a.png"]
    umask = os.umask(0)
    os.umask(umask)
    for name in ("a.exr", "a.png"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask


def test_failed_write_keeps_existing_file_and_removes_temporary(tmp_path, monkeypatch):
    path = tmp_path / "kept.exr"
    original = {"Y": np.full((2, 2), 7.0, np.float32)}
    imageio.write_exr(path, original)

    class HalfWritingFile:
        """Stands in for OpenEXR.File: writes a partial file, then fails like a full disk."""

        def __init__(self, header, channels):
            pass

        def write(self, filename):
            with open(filename, "wb") as stream:
                stream.write(b"v/1\x01partial")
            raise RuntimeError("No space left on device")

    monkeypatch.setattr(imageio.OpenEXR, "File", HalfWritingFile)
    with pytest.raises(RuntimeError, match="No space"):
        imageio.write_exr(path, {"Y": np.zeros((2, 2), np.float32)})
    monkeypatch.undo()
    assert_array_equal(imageio.read_exr(path)["Y"], original["Y"])
    assert _temporaries(tmp_path) == []


@pytest.mark.parametrize("content", [None, b"not an EXR file at all"])
def test_unreadable_exr_raises_user_error_naming_the_file(tmp_path, content):
    path = tmp_path / "broken.exr"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(UserError, match="broken.exr"):
        imageio.read_exr(path)


@pytest.mark.parametrize("kept", [0.01, 0.5, 0.99, -1])
@pytest.mark.parametrize("suffix", [".exr", ".png"])
def test_truncated_image_raises_user_error_naming_the_file(tmp_path, kept, suffix):
    path = tmp_path / f"cut{suffix}"
    image = np.random.default_rng(0).random((64, 64, 3))
    if suffix == ".exr":
        imageio.write_exr_image(path, image, {"diffuse": image})
    else:
        imageio.write_png_preview(path, image)
    data = path.read_bytes()
    # A fraction of the file, or all but its last byte.
    path.write_bytes(data[: int(len(data) * kept)] if kept > 0 else data[:-1])
    with pytest.raises(UserError, match=f"cut{suffix}"):
        imageio.read_image(path)


def test_png_preview_encodes_known_linear_values_to_srgb_levels(tmp_path):
    # Hand values of the sRGB curve: 12.92 * 0.0031308 * 255 = 10.31 -> 10;
    # (1.055 * 0.5 ** (1 / 2.4) - 0.055) * 255 = 187.52 -> 188; out-of-range values clip.
    linear = np.array([[0.0, 1.0, 0.0031308, 0.5, 2.0, -1.0]])
    imageio.write_png_preview(tmp_path / "p.png", np.repeat(linear[..., None], 3, axis=-1))
    levels = np.asarray(Image.open(tmp_path / "p.png"))
    assert levels.shape == (1, 6, 3)
    assert_array_equal(levels[0, :, 0], [0, 255, 10, 188, 255, 0])


def test_png_preview_exposure_is_in_stops(tmp_path):
    imageio.write_png_preview(tmp_path / "e.png", np.full((1, 1, 3), 0.25), exposure=1.0)
    assert_array_equal(np.asarray(Image.open(tmp_path / "e.png"))[0, 0], [188, 188, 188])


def test_png_preview_rejects_non_finite_values(tmp_path):
    with pytest.raises(ValueError, match="1 NaN or infinite"):
        imageio.write_png_preview(tmp_path / "n.png", np.array([[[np.nan, 0, 0]]]))


def test_srgb_decode_inverts_encode():
    linear = np.linspace(0, 1, 1001)
    assert_allclose(imageio.srgb_decode(imageio.srgb_encode(linear)), linear, atol=1e-12)


def test_read_image_decodes_png_to_linear(tmp_path):
    linear = np.random.default_rng(2).random((4, 5, 3))
    imageio.write_png_preview(tmp_path / "x.png", linear)
    image, aovs = imageio.read_image(tmp_path / "x.png")
    assert image.dtype == np.float64 and image.shape == (4, 5, 3) and aovs == {}
    # 8-bit rounding moves an encoded value by <= 0.5/255; the decode's slope is <= 2.4/1.055 < 2.3.
    assert_allclose(image, linear, atol=2.3 * 0.5 / 255)


def test_read_image_exr_gives_float64_rgb_and_other_channels_as_aovs(tmp_path):
    image = np.random.default_rng(3).random((3, 3, 3)).astype(np.float32)
    depth = np.full((3, 3), 2.5, np.float32)
    imageio.write_exr_image(tmp_path / "r.exr", image, {"depth": depth})
    read, aovs = imageio.read_image(tmp_path / "r.exr")
    assert read.dtype == np.float64
    assert_array_equal(read, image)
    assert list(aovs) == ["depth"]
    assert_array_equal(aovs["depth"], depth)


def test_read_image_npy_is_taken_as_is(tmp_path):
    array = np.random.default_rng(4).random((2, 3, 3))
    np.save(tmp_path / "a.npy", array)
    read, aovs = imageio.read_image(tmp_path / "a.npy")
    assert_array_equal(read, array)
    assert aovs == {}


@pytest.mark.parametrize(
    ("name", "prepare", "message"),
    [
        ("image.tiff", lambda p: p.write_bytes(b"II*\x00"), "unsupported image type '.tiff'"),
        ("grey.npy", lambda p: np.save(p, np.zeros((2, 2))), r"expected a real-valued \(H, W, 3\)"),
        ("complex.npy", lambda p: np.save(p, np.zeros((2, 2, 3), np.complex64)),
         r"expected a real-valued \(H, W, 3\) array, got complex64"),
        ("depth.exr", lambda p: imageio.write_exr(p, {"depth": np.zeros((2, 2), np.float32)}), "lack"),
        ("junk.png", lambda p: p.write_bytes(b"junk"), "cannot read as PNG"),
    ],
)
def test_read_image_raises_user_error_naming_the_file(tmp_path, name, prepare, message):
    path = tmp_path / name
    prepare(path)
    with pytest.raises(UserError, match=message) as raised:
        imageio.read_image(path)
    assert name in str(raised.value)
