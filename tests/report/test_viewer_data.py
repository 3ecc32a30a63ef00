"""The viewer's data files: values survive the round trip at the stored precision, one lazy file per viewer,
bad input rejected with the entry named, and the page's policy allows exactly the viewer's own script."""

from __future__ import annotations

import base64
import hashlib
import json
import re

import numpy as np
import pytest
from synthetic_report import HEIGHT, WIDTH, build_report, shaded_disc

from harness.report import write_report
from harness.report.viewer import DATA_FOLDER, viewer_script, write_viewer_data

PREFIX = "window.harnessViewerData = window.harnessViewerData || {};\n"


def payload_of(out_dir, spec) -> dict:
    """The JSON a data file registers under its key."""
    text = (out_dir / spec["data"]).read_text()
    assert text.startswith(PREFIX)
    assignment = f"window.harnessViewerData[{json.dumps(spec['key'])}] = "
    body = text[len(PREFIX):]
    assert body.startswith(assignment) and body.endswith(";\n")
    return json.loads(body[len(assignment):-2])


def decoded(text: str, dtype: str, shape: tuple[int, ...]) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype=np.dtype(dtype).newbyteorder("<")).reshape(shape)


def random_layers(rng) -> dict[str, np.ndarray]:
    # Values above 1 (highlights), tiny ones and an infinity (a broken render) must all come back.
    reference = rng.uniform(0, 2, (HEIGHT, WIDTH, 3))
    reference[0, 0] = [1e-5, 65504.0, np.inf]
    return {"reference": reference, "test": reference * rng.uniform(0.9, 1.1, reference.shape)}


@pytest.mark.parametrize("dtype", ["float16", "float32"])
def test_values_round_trip_at_the_stored_precision(tmp_path, dtype):
    rng = np.random.default_rng(1)
    layers = random_layers(rng)
    depth = rng.uniform(1, 10, (HEIGHT, WIDTH))
    normal = {f"normal.{c}": rng.uniform(-1, 1, (HEIGHT, WIDTH)) for c in "ZXY"}  # the order they come in
    masks = {"interior": rng.uniform(size=(HEIGHT, WIDTH)) < 0.3, "none": np.zeros((HEIGHT, WIDTH), bool)}
    flip = rng.uniform(0, 1, (HEIGHT, WIDTH))
    spec = write_viewer_data(tmp_path, "scene_1", layers, aovs={"depth": depth, **normal}, masks=masks,
                             error_maps={"test": {"flip": flip}}, dtype=dtype)
    payload = payload_of(tmp_path, spec)
    assert (payload["width"], payload["height"], payload["dtype"]) == (WIDTH, HEIGHT, dtype)
    for label, image in layers.items():
        assert np.array_equal(decoded(payload["layers"][label], dtype, image.shape), image.astype(dtype))
    aovs = {aov["name"]: aov for aov in payload["aovs"]}
    assert aovs["normal"]["components"] == ["X", "Y", "Z"]
    expected_normal = np.stack([normal[f"normal.{c}"] for c in "XYZ"], axis=-1).astype(dtype)
    assert np.array_equal(decoded(aovs["normal"]["data"], dtype, (HEIGHT, WIDTH, 3)), expected_normal)
    assert np.array_equal(decoded(aovs["depth"]["data"], dtype, (HEIGHT, WIDTH, 1))[..., 0], depth.astype(dtype))
    for name, mask in masks.items():
        bits = np.unpackbits(np.frombuffer(base64.b64decode(payload["masks"][name]), np.uint8), bitorder="little")
        assert np.array_equal(bits[: mask.size].reshape(mask.shape).astype(bool), mask)
    assert np.array_equal(decoded(payload["errors"]["test"]["flip"], dtype, flip.shape), flip.astype(dtype))
    assert spec["layers"] == ["reference", "test"] and spec["aovs"] == ["depth", "normal"]
    assert spec["masks"] == ["interior", "none"] and spec["errors"] == {"test": ["flip"]}


def test_each_viewer_has_its_own_file_and_the_page_holds_none_of_the_data(tmp_path):
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    model = build_report(out_dir, viewers=True)
    page = write_report(out_dir, model).read_text()
    files = sorted(p.name for p in (out_dir / DATA_FOLDER).iterdir())
    assert files == ["Disc_A.js", "Disc_B.js"]
    for scene in model["scenes"]:
        assert f'data-src="{DATA_FOLDER}/{scene["viewer"]["key"]}.js"' in page
        # The page names the file; none of the (lazy) payload is in it.
        assert payload_of(out_dir, scene["viewer"])["layers"]["reference"][:64] not in page
    assert len(page) < sum((out_dir / DATA_FOLDER / name).stat().st_size for name in files) / 4


def test_page_policy_allows_only_its_own_inline_script_and_the_folders_scripts(tmp_path):
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    page = write_report(out_dir, build_report(out_dir, viewers=True)).read_text()
    policy = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', page).group(1)
    directives = dict(part.strip().split(" ", 1) for part in policy.split(";"))
    assert directives["default-src"] == "'none'"  # no network, no frame, no fetch
    digest = base64.b64encode(hashlib.sha256(viewer_script().encode()).digest()).decode()
    assert directives["script-src"] == f"'self' 'sha256-{digest}'"
    inline = re.findall(r"<script>(.*?)</script>", page, flags=re.S)
    assert inline == [viewer_script()]
    assert "<script src" not in page  # data files are inserted by the script when a viewer is shown


def test_page_without_viewers_runs_no_script(report):
    out_dir, model = report
    page = write_report(out_dir, model).read_text()
    assert "script-src" not in page and "<script" not in page


SHAPE = (HEIGHT, WIDTH)


@pytest.mark.parametrize(
    ("arguments", "where"),
    [
        ({"key": "../escape"}, "key"),
        ({"dtype": "float64"}, "dtype"),
        ({"layers": {}}, "layers"),
        ({"layers": {"reference": shaded_disc(), "small": shaded_disc()[:10]}}, r"layers\['small'\]"),
        ({"layers": {"reference": shaded_disc()[..., :2]}}, r"layers\['reference'\]"),
        ({"layers": {"reference": (shaded_disc() * 255).astype(np.uint8)}}, r"layers\['reference'\]"),
        ({"layers": {"": shaded_disc()}}, "layers"),
        ({"aovs": {"depth": np.zeros((4, 4))}}, r"aovs\['depth'\]"),
        ({"masks": {"interior": np.ones(SHAPE)}}, r"masks\['interior'\]"),
        ({"masks": {"interior": np.ones((4, 4), bool)}}, r"masks\['interior'\]"),
        ({"error_maps": {"reference": {"flip": np.zeros(SHAPE)}}}, r"error_maps\['reference'\]"),
        ({"error_maps": {"phong": {"flip": np.zeros(SHAPE)}}}, r"error_maps\['phong'\]"),
        ({"error_maps": {"test": {"flip": np.zeros((3,))}}}, r"error_maps\['test'\]\['flip'\]"),
    ],
)
def test_bad_input_is_rejected_naming_the_entry_and_nothing_is_written(tmp_path, arguments, where):
    call = {"key": "scene", "layers": {"reference": shaded_disc(), "test": shaded_disc(levels=4)}, **arguments}
    with pytest.raises(ValueError, match=rf"^{where}: "):
        write_viewer_data(tmp_path, **call)
    assert not (tmp_path / DATA_FOLDER).exists()


def test_model_rejects_a_viewer_whose_data_file_is_missing(tmp_path):
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    model = build_report(out_dir, viewers=True)
    (out_dir / model["scenes"][1]["viewer"]["data"]).unlink()
    with pytest.raises(ValueError, match=r"^model\.scenes\[1\]\.viewer\.data: "):
        write_report(out_dir, model)


def test_model_rejects_two_viewers_with_one_key(tmp_path):
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    model = build_report(out_dir, viewers=True)
    model["scenes"][1]["viewer"] = model["scenes"][0]["viewer"]
    with pytest.raises(ValueError, match=r"^model\.scenes\[1\]\.viewer\.key: 'Disc_A' is used by another"):
        write_report(out_dir, model)
