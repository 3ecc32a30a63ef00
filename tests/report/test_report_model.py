"""The report model: errors name the bad key, absent sections are left out, every string is escaped."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from synthetic_report import PageOutline

from harness import imageio
from harness.report import format_value, validate_model, write_report
from harness.report._render import MISSING, PIXEL_ART_MAX_WIDTH


def test_synthetic_model_is_valid_and_written_to_index_html(report):
    out_dir, model = report
    validate_model(model, out_dir)
    index = write_report(out_dir, model)
    assert index == out_dir / "index.html"
    page = PageOutline(index.read_text(encoding="utf-8"))
    assert page.toc_links == [f"#{identifier}" for identifier in page.section_ids]


def test_missing_image_file_is_rejected_naming_its_key(report):
    out_dir, model = report
    (out_dir / "Disc_B" / "gouraud_error.png").unlink()
    with pytest.raises(ValueError, match=r"^model\.scenes\[1\]\.renders\[1\]\.heatmap_png: .*does not exist"):
        write_report(out_dir, model)
    assert not (out_dir / "index.html").exists()


def test_structure_is_checked_without_a_folder_and_files_only_with_one(report):
    out_dir, model = report
    model["scenes"][0]["reference"]["png"] = "nowhere.png"
    validate_model(model)
    with pytest.raises(
        ValueError, match=r"model\.scenes\[0\]\.reference\.png: 'nowhere\.png' does not exist"
    ):
        validate_model(model, out_dir)


def test_file_that_is_not_an_image_is_rejected(report):
    out_dir, model = report
    model["sections"][0]["figures"][0]["png"] = "reference/manifest.json"
    with pytest.raises(ValueError, match=r"model\.sections\[0\]\.figures\[0\]\.png: .*not a readable PNG"):
        write_report(out_dir, model)


@pytest.mark.parametrize(
    "path", ["../outside.png", "/abs/image.png", "https://cdn.example/x.png", "file:///x.png", "a\\b.png"]
)
def test_paths_that_leave_the_report_folder_are_rejected(report, path):
    _, model = report
    model["scenes"][0]["renders"][2]["png"] = path
    with pytest.raises(ValueError, match=r"^model\.scenes\[0\]\.renders\[2\]\.png: "):
        validate_model(model)


def _metrics_all(model):
    return model["scenes"][0]["renders"][0]["metrics"]["all"]


@pytest.mark.parametrize(
    ("edit", "key_path"),
    [
        pytest.param(
            lambda m: m["scenes"][0]["renders"][0].update(heatmap="x.png"),
            r"model\.scenes\[0\]\.renders\[0\]\.heatmap: unknown key",
            id="misspelt key",
        ),
        pytest.param(lambda m: m.pop("title"), r"model: missing key 'title'", id="no title"),
        pytest.param(lambda m: m.update(title=3), r"model\.title: must be a str", id="title not str"),
        pytest.param(lambda m: m.update(generated="yesterday"), r"model\.generated: .*ISO 8601", id="time"),
        pytest.param(
            lambda m: m["summary"]["rows"].append([1, 2]),
            r"model\.summary\.rows\[2\]: has 2 cells.* 4 columns",
            id="short row",
        ),
        pytest.param(
            lambda m: m["summary"]["rows"][0].__setitem__(1, [1]),
            r"model\.summary\.rows\[0\]\[1\]: must be",
            id="list in cell",
        ),
        pytest.param(
            lambda m: _metrics_all(m).pop("count"), r"metrics\.all: missing key 'count'", id="no count"
        ),
        pytest.param(lambda m: _metrics_all(m).update(count=-1), r"metrics\.all\.count", id="negative count"),
        pytest.param(
            lambda m: _metrics_all(m).update(ssim=[1]), r"metrics\.all\.ssim: must be", id="list metric"
        ),
        pytest.param(
            lambda m: m["scenes"][0]["renders"][1].update(label="flat"),
            r"renders\[1\]\.label: 'flat' is used twice",
            id="repeated label",
        ),
        pytest.param(
            lambda m: m["scenes"][1].update(name="disc a"),
            r"model\.scenes\[1\]\.name: .*'scene-disc-a', already used",
            id="scene ids collide",
        ),
        pytest.param(
            lambda m: m["sections"][1].update(id="mach-bands"),
            r"model\.sections\[1\]\.id: .*already used",
            id="repeated section id",
        ),
        pytest.param(
            lambda m: m["sections"][1].update(id="summary"),
            r"model\.sections\[1\]\.id: 'summary' is reserved",
            id="reserved id",
        ),
        pytest.param(
            lambda m: m["sections"][1].update(id="scene-x"),
            r"model\.sections\[1\]\.id: 'scene-x' is reserved",
            id="scene id prefix",
        ),
        pytest.param(
            lambda m: m["sections"][1].update(id="Has Space"),
            r"model\.sections\[1\]\.id: must match",
            id="bad id",
        ),
        pytest.param(
            lambda m: m["metrics"]["psnr"].update(better="up"),
            r"model\.metrics\.psnr\.better: must be 'lower'",
            id="bad direction",
        ),
        pytest.param(
            lambda m: m["reference_set"].update(manifest_sha256="abc"),
            r"model\.reference_set\.manifest_sha256",
            id="bad digest",
        ),
        pytest.param(
            lambda m: m["environment"].update(cpu={"cores": 2}),
            r"model\.environment\.cpu: must be a str",
            id="nested environment",
        ),
        pytest.param(lambda m: m.update(scenes={}), r"model\.scenes: must be a list", id="scenes not list"),
        pytest.param(
            lambda m: m["scenes"][0].pop("reference"),
            r"model\.scenes\[0\]\.renders: renders are shown beside the reference",
            id="renders without reference",
        ),
        pytest.param(
            lambda m: m["summary"].update(links=["scene-disc-a"]),
            r"model\.summary\.links: has 1 entries, the table has 2 rows",
            id="links not one per row",
        ),
        pytest.param(
            lambda m: m["summary"].update(links=["scene-disc-a", "scene-nowhere"]),
            r"model\.summary\.links\[1\]: 'scene-nowhere' is no section id",
            id="link to no section",
        ),
        pytest.param(lambda m: m.update(scenes_title=""), r"model\.scenes_title: is empty", id="empty scenes title"),
    ],
)
def test_bad_model_is_rejected_naming_the_key(report, edit, key_path):
    _, model = report
    edit(model)
    with pytest.raises(ValueError, match=key_path):
        validate_model(model)


def test_failed_write_leaves_the_previous_report_untouched(report):
    out_dir, model = report
    index = write_report(out_dir, model)
    before = index.read_bytes()
    broken = copy.deepcopy(model)
    broken["scenes"][0]["renders"][0]["png"] = "missing.png"
    with pytest.raises(ValueError):
        write_report(out_dir, broken)
    assert index.read_bytes() == before
    assert [path.name for path in out_dir.iterdir() if path.name.startswith(".")] == []


def test_out_dir_must_exist(tmp_path):
    with pytest.raises(ValueError, match="out_dir: .* is not a directory"):
        write_report(tmp_path / "absent", {"title": "t"})


def test_title_only_model_has_no_sections_and_no_contents(tmp_path):
    page = PageOutline(write_report(tmp_path, {"title": "Just a title"}).read_text())
    assert page.section_ids == []
    assert "nav" not in page.tags and "table" not in page.tags and "img" not in page.tags
    assert "Just a title" in page.text


@pytest.mark.parametrize(
    ("kept", "section_ids"),
    [
        ({"summary"}, ["summary"]),
        ({"scenes"}, ["scenes", "scene-disc-a", "scene-disc-b"]),
        ({"sections"}, ["mach-bands", "speed"]),
        ({"metrics", "environment"}, ["metrics", "environment"]),
        ({"reference_set"}, ["reference-set"]),
    ],
)
def test_absent_sections_are_left_out_of_page_and_contents(report, kept, section_ids):
    out_dir, model = report
    partial = {key: value for key, value in model.items() if key in kept or key == "title"}
    page = PageOutline(write_report(out_dir, partial).read_text())
    assert page.section_ids == section_ids
    assert page.toc_links == [f"#{identifier}" for identifier in section_ids]


def test_empty_scene_and_section_lists_are_left_out(report):
    out_dir, model = report
    page = PageOutline(
        write_report(out_dir, {"title": "t", "scenes": [], "sections": [], "environment": {}}).read_text()
    )
    assert page.section_ids == []


def test_scene_without_metrics_or_heat_maps_shows_only_its_images(report):
    out_dir, model = report
    for render in model["scenes"][0]["renders"]:
        del render["metrics"], render["heatmap_png"]
    page_text = write_report(out_dir, {"title": "t", "scenes": model["scenes"][:1]}).read_text()
    page = PageOutline(page_text)
    assert [image["src"] for image in page.images] == [
        "Disc_A/reference.png",
        "Disc_A/flat.png",
        "Disc_A/gouraud.png",
        "Disc_A/phong.png",
    ]
    assert "table" not in page.tags
    assert "heat map" not in page_text.lower()


def test_scene_without_reference_has_no_image_tiles_and_table_rows_link_to_its_section(report):
    out_dir, model = report
    scene = model["scenes"][0]
    del scene["reference"], scene["renders"]
    model["scenes_title"] = "Cases"
    model["summary"]["links"] = ["scene-disc-a", None]
    page = write_report(out_dir, model).read_text(encoding="utf-8")
    section = page.split('<section id="scene-disc-a"', 1)[1].split("</section>", 1)[0]
    assert '<div class="grid"' not in section and "<img" not in section
    assert '<h2>Cases</h2>' in page and '<a href="#scenes">Cases</a>' in page
    summary = page.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    rows = summary.split("<tbody>", 1)[1].split("</tr>")
    assert '<a href="#scene-disc-a">' in rows[0] and "<a " not in rows[1]


def test_render_without_heat_map_gets_a_placeholder_beside_the_others(report):
    out_dir, model = report
    del model["scenes"][0]["renders"][1]["heatmap_png"]
    page_text = write_report(out_dir, {"title": "t", "scenes": model["scenes"][:1]}).read_text()
    assert page_text.count('class="tile empty">no heat map') == 1
    assert sum("_error.png" in image["src"] for image in PageOutline(page_text).images) == 2


def test_every_string_is_escaped(report):
    out_dir, model = report
    hostile = '<script>alert("x")</script> & <b>'
    model["title"] = hostile
    model["scenes"][0]["name"] = hostile
    model["scenes"][0]["renders"][0]["label"] = hostile
    model["summary"]["rows"][0][0] = hostile
    model["sections"][0]["figures"][0]["caption"] = hostile
    model["environment"][hostile] = hostile
    page_text = write_report(out_dir, model).read_text()
    page = PageOutline(page_text)
    assert "script" not in page.tags and "b" not in page.tags
    assert "<script" not in page_text and "<b>" not in page_text
    # At least once for each of the six places it was put (some appear more often: title, TOC, alt text).
    assert sum(hostile in text for text in page.text) >= 6


def test_dict_valued_metrics_are_spread_over_columns(report):
    out_dir, model = report
    page_text = write_report(out_dir, model).read_text()
    assert "<th>z_test.consistent</th>" in page_text
    assert '<th class="num">z_test.rejected</th>' in page_text


def test_best_value_per_mask_is_bold_in_the_direction_of_the_metric(report):
    out_dir, model = report
    values = {"flat": (0.3, 20.0), "gouraud": (0.1, 40.0), "phong": (0.2, 30.0)}
    for render in model["scenes"][0]["renders"]:
        mean_abs, psnr = values[render["label"]]
        render["metrics"] = {"all": {"count": 10, "mean_abs": mean_abs, "psnr": psnr, "max_abs": 0.5}}
    page = PageOutline(write_report(out_dir, {**model, "scenes": model["scenes"][:1]}).read_text())
    # Lowest mean |Δ| and highest PSNR are both Gouraud's; max_abs has no direction, so it is never bold.
    assert page.best_cells == [format_value(0.1), format_value(40.0)]


def test_small_images_are_pixelated_and_wide_ones_are_not(report):
    out_dir, model = report
    page = PageOutline(write_report(out_dir, model).read_text())
    by_source = {image["src"]: image for image in page.images}
    assert by_source["Disc_A/flat.png"].get("class") == "px"
    wide = by_source["figures/profile.png"]
    assert int(wide["width"]) > PIXEL_ART_MAX_WIDTH and "class" not in wide
    crop = by_source["figures/crop.png"]
    # The 30x20 crop is enlarged by an integer factor, so its pixels stay equal squares.
    assert crop.get("class") == "px" and int(crop["width"]) % 30 == 0 and int(crop["width"]) // 30 > 1
    assert int(crop["width"]) * 20 == int(crop["height"]) * 30
    assert all(image["alt"].strip() for image in page.images)


def test_paths_with_spaces_are_url_encoded(report):
    out_dir, model = report
    imageio.write_png_preview(out_dir / "a b.png", np.full((4, 4, 3), 0.5))
    model["sections"][0]["figures"][0]["png"] = "a b.png"
    page = PageOutline(write_report(out_dir, model).read_text())
    assert "a%20b.png" in [image["src"] for image in page.images]


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (None, MISSING),
        (True, "yes"),
        (np.False_, "no"),
        (19200, "19,200"),
        (np.int64(3), "3"),
        (0.0, "0"),
        (0.012346, "0.01235"),
        (1.0, "1.000"),
        (31.456, "31.46"),
        (1234.56, "1,235"),
        (0.00012346, "0.0001235"),
        (1.2346e-5, "1.235e-5"),
        (-2.5e7, "-2.500e7"),
        (math.inf, "∞"),
        (-math.inf, "-∞"),
        (math.nan, "NaN"),
        (np.float32(0.5), "0.5000"),
        ("phong", "phong"),
    ],
)
def test_format_value(value, text):
    assert format_value(value) == text


def test_pixel_count_is_shown_once_per_mask_unless_the_renders_disagree(report):
    out_dir, model = report
    scene = model["scenes"][0]
    for index, render in enumerate(scene["renders"]):
        render["metrics"] = {
            "same": {"count": 7, "mean_abs": 0.1},
            "differs": {"count": 10 + index, "mean_abs": 0.1},
        }
    page_text = write_report(out_dir, {"title": "t", "scenes": [scene]}).read_text()
    assert page_text.count('<td class="num" rowspan="3">7</td>') == 1
    assert [page_text.count(f'<td class="num">{count}</td>') for count in (10, 11, 12)] == [1, 1, 1]
