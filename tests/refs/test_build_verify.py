"""Building a reference set, resuming it, and verifying it: what is kept, what is redone, what is reported."""

from __future__ import annotations

import json
import os

import pytest

from harness import refs
from harness.errors import SceneError, UserError
from harness.imageio import read_exr


def _build(items, out):
    """Build in this process; returns the manifest and the ``(event, key)`` pairs reported."""
    events = []
    manifest = refs.build(items, out, progress=lambda event, item, record: events.append((event, item.key)))
    return manifest, events


def _problems(out):
    return sorted((p.file, p.kind) for p in refs.verify(out)[1])


def test_built_set_lists_every_item_and_verifies(tmp_path, tiny_items):
    out = tmp_path / "set"
    manifest, events = _build(tiny_items, out)
    keys = [item.key for item in tiny_items]
    assert sorted(events) == sorted(("done", k) for k in keys)
    assert sorted(manifest["items"]) == sorted(keys)
    for key, record in manifest["items"].items():
        assert sorted(record["files"]) == [f"{key}.exr", f"{key}.png"]
        assert (out / f"{key}.exr").is_file() and (out / f"{key}.png").is_file()
    assert json.loads((out / refs.MANIFEST).read_text()) == manifest
    assert _problems(out) == []


def test_second_build_skips_every_item_and_rewrites_no_record(tmp_path, tiny_items, record_times):
    out = tmp_path / "set"
    _build(tiny_items, out)
    before = record_times(out)
    _, events = _build(tiny_items, out)
    assert sorted(events) == sorted(("skip", item.key) for item in tiny_items)
    assert record_times(out) == before


def test_scene_path_spelled_differently_is_the_same_item(tmp_path, tiny_items, monkeypatch):
    out = tmp_path / "set"
    _build(tiny_items, out)
    monkeypatch.chdir(tmp_path)
    relative = [refs.Item(os.path.relpath(item.scene, tmp_path), item.geometry) for item in tiny_items]
    _, events = _build(relative, out)
    assert {event for event, _ in events} == {"skip"}


def _damage_record_text(out, key):
    (out / refs.ITEMS_DIR / f"{key}.json").write_text("{ not json")


def _damage_record_type(out, key):
    (out / refs.ITEMS_DIR / f"{key}.json").write_text("[1, 2, 3]\n")


def _damage_record_files(out, key):
    path = out / refs.ITEMS_DIR / f"{key}.json"
    record = json.loads(path.read_text())
    record["files"] = {}
    path.write_text(json.dumps(record))


def _damage_record_bytes(out, key):
    (out / refs.ITEMS_DIR / f"{key}.json").write_bytes(b"\xff\xfe\x00")


def _delete_image(out, key):
    (out / f"{key}.exr").unlink()


def _overwrite_preview(out, key):
    (out / f"{key}.png").write_bytes(b"not a png")


@pytest.mark.parametrize("damage", [_damage_record_text, _damage_record_type, _damage_record_files,
                                    _damage_record_bytes, _delete_image, _overwrite_preview])
def test_damaged_item_is_rendered_again_and_the_others_kept(tmp_path, tiny_items, damage):
    out = tmp_path / "set"
    _build(tiny_items, out)
    victim = tiny_items[1].key
    damage(out, victim)
    _, events = _build(tiny_items, out)
    expected = [("done" if item.key == victim else "skip", item.key) for item in tiny_items]
    assert sorted(events) == sorted(expected)
    assert _problems(out) == []


def test_scene_edited_after_the_build_renders_its_items_again(tmp_path, tiny_items, tiny_scenes):
    out = tmp_path / "set"
    _build(tiny_items, out)
    edited = tiny_scenes[0]
    edited.write_text(edited.read_text().replace("intensity = 0.1", "intensity = 0.2"))
    _, events = _build(tiny_items, out)
    assert sorted(events) == sorted(("done" if item.scene == str(edited) else "skip", item.key)
                                    for item in tiny_items)


def test_items_of_an_earlier_build_stay_in_the_manifest(tmp_path, tiny_items):
    out = tmp_path / "set"
    _build(tiny_items[:1], out)
    manifest, _ = _build(tiny_items[1:], out)
    assert sorted(manifest["items"]) == sorted(item.key for item in tiny_items)


def test_build_replaces_an_unreadable_manifest(tmp_path, tiny_items):
    out = tmp_path / "set"
    _build(tiny_items, out)
    (out / refs.MANIFEST).write_text("{ truncated")
    manifest, events = _build(tiny_items, out)
    assert {event for event, _ in events} == {"skip"}
    assert sorted(manifest["items"]) == sorted(item.key for item in tiny_items)
    assert _problems(out) == []


# -- verify ----------------------------------------------------------------------------------------

@pytest.fixture
def built(tmp_path, tiny_items):
    """A freshly built tiny set: (folder, manifest)."""
    out = tmp_path / "set"
    manifest, _ = _build(tiny_items, out)
    return out, manifest


def test_verify_reports_a_deleted_file_as_missing(built):
    out, manifest = built
    key = next(iter(manifest["items"]))
    (out / f"{key}.png").unlink()
    assert _problems(out) == [(f"{key}.png", "missing")]


def test_verify_reports_one_edited_byte_of_a_readable_exr_as_changed(built):
    out, manifest = built
    key, record = next(iter(manifest["items"].items()))
    exr = out / f"{key}.exr"
    # One hex digit of the scene hash stored in the EXR header: the file still reads, its digest differs.
    data = bytearray(exr.read_bytes())
    at = data.index(record["scene_hash"].encode())
    data[at] = ord("0") if data[at] != ord("0") else ord("1")
    exr.write_bytes(bytes(data))
    read_exr(exr)
    assert _problems(out) == [(f"{key}.exr", "changed")]


@pytest.mark.parametrize("suffix", [".exr", ".png"])
def test_verify_reports_a_truncated_image_as_corrupt(built, suffix):
    out, manifest = built
    key = next(iter(manifest["items"]))
    image = out / f"{key}{suffix}"
    image.write_bytes(image.read_bytes()[: image.stat().st_size // 2])
    assert _problems(out) == [(f"{key}{suffix}", "corrupt")]


def test_verify_reports_a_scene_edited_after_the_build_as_stale(built, tiny_scenes):
    out, manifest = built
    edited = tiny_scenes[1]
    edited.write_text(edited.read_text().replace("intensity = 0.1", "intensity = 0.3"))
    stale_items = [k for k, r in manifest["items"].items() if refs.recorded_scene_file(out, r) == str(edited)]
    assert len(stale_items) == 2
    assert _problems(out) == [(str(edited), "stale")] * 2


def test_verify_reports_a_scene_that_no_longer_loads_as_stale(built, tiny_scenes):
    out, _ = built
    tiny_scenes[0].write_text("[camera\n")
    assert _problems(out) == [(str(tiny_scenes[0]), "stale")] * 2


def test_verify_refuses_a_manifest_that_is_not_one(tmp_path):
    (tmp_path / refs.MANIFEST).write_text("[]")
    with pytest.raises(UserError, match="not a reference-set manifest"):
        refs.verify(tmp_path)


# -- refused input ---------------------------------------------------------------------------------

def test_two_items_with_one_key_are_refused_before_anything_is_written(tmp_path, tiny_scenes):
    twin = tmp_path / "other" / tiny_scenes[0].name
    twin.parent.mkdir()
    twin.write_text(tiny_scenes[0].read_text())
    out = tmp_path / "set"
    with pytest.raises(UserError) as error:
        refs.build(refs.reference_items([tiny_scenes[0], twin]), out)
    assert str(tiny_scenes[0]) in str(error.value) and str(twin) in str(error.value)
    assert not out.exists()


def test_scene_that_fails_to_load_is_named_and_nothing_is_rendered(tmp_path, tiny_scenes):
    broken = tmp_path / "broken.toml"
    broken.write_text(tiny_scenes[0].read_text().replace("radius = 1.0", "radius = -1.0"))
    out = tmp_path / "set"
    with pytest.raises(SceneError) as error:
        refs.build(refs.reference_items([tiny_scenes[1], broken]), out)
    assert str(error.value).startswith(f"{broken}: ")
    assert not list(out.glob("*.exr"))


@pytest.mark.parametrize("options", [{"executor": "threads"}, {"scheduler": "tcp://127.0.0.1:8786"}, {"workers": 0}])
def test_bad_executor_options_are_refused_naming_the_parameter_not_a_flag(tmp_path, tiny_items, options):
    """A Python caller is told about the parameter it passed; only the command line speaks of flags."""
    from harness.errors import ParameterError

    (parameter,) = options
    with pytest.raises(ParameterError, match=f"^{parameter}: ") as error:
        refs.build(tiny_items, tmp_path / "set", **options)
    assert error.value.parameter == parameter and "--" not in str(error.value)


# -- scene files named relative to the set -------------------------------------------------------------------

def test_manifest_names_each_scene_file_relative_to_the_set(built, tiny_scenes):
    out, manifest = built
    for record in manifest["items"].values():
        assert record["format"] == refs.FORMAT_VERSION
        assert not os.path.isabs(record["item"]["scene"])
        assert os.path.samefile(out / record["item"]["scene"], refs.recorded_scene_file(out, record))
    assert {refs.recorded_scene_file(out, r) for r in manifest["items"].values()} == {str(p) for p in tiny_scenes}


def test_set_moved_with_its_scenes_verifies_from_anywhere_against_the_moved_scenes(built, tmp_path, monkeypatch):
    import shutil

    out, _ = built
    moved = tmp_path / "elsewhere"
    shutil.copytree(tmp_path / "scenes", moved / "scenes")
    shutil.copytree(out, moved / "set")
    monkeypatch.chdir(moved / "scenes")
    assert _problems("../set") == []
    edited = moved / "scenes" / "diffuse_sphere.toml"  # the moved scene is the one checked
    edited.write_text(edited.read_text().replace("intensity = 0.1", "intensity = 0.3"))
    assert _problems("../set") == [(os.path.join("..", "scenes", "diffuse_sphere.toml"), "stale")] * 2


@pytest.mark.parametrize("render", [False, True])
def test_set_moved_without_its_scenes_is_never_reported_ok(built, tmp_path, render):
    """Whether an item is still its scene's cannot be told without the scene file: each is "unchecked"."""
    import shutil

    out, manifest = built
    moved = shutil.copytree(out, tmp_path / "elsewhere" / "set")
    problems = refs.verify(moved, render=render)[1]
    assert sorted((p.kind, p.detail.split(":")[0]) for p in problems) == [("unchecked", "not checked")] * len(
        manifest["items"])


def test_cli_verify_of_a_set_without_its_scenes_exits_1_saying_not_checked(built, tmp_path, capsys):
    import shutil

    from harness.cli import main

    out, manifest = built
    moved = shutil.copytree(out, tmp_path / "elsewhere" / "set")
    assert main(["refs", "verify", str(moved), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False
    assert [p["kind"] for p in report["problems"]] == ["unchecked"] * len(manifest["items"])


@pytest.mark.parametrize("spelling", ["absolute", "from the working directory"])
def test_old_manifest_naming_scene_files_as_given_still_verifies(built, tiny_scenes, tmp_path, monkeypatch,
                                                                  spelling):
    """Records of format 1 (no "format", no "size") named the scene file as the build was given it."""
    out, manifest = built
    monkeypatch.chdir(tmp_path)
    for record in manifest["items"].values():
        del record["format"], record["item"]["size"]
        scene = refs.recorded_scene_file(out, {**record, "format": 2})
        record["item"]["scene"] = scene if spelling == "absolute" else os.path.relpath(scene, tmp_path)
    (out / refs.MANIFEST).write_text(json.dumps({**manifest, "format": 1}))
    assert _problems(out) == []
    tiny_scenes[0].write_text(tiny_scenes[0].read_text().replace("intensity = 0.1", "intensity = 0.3"))
    assert [kind for _, kind in _problems(out)] == ["stale"] * 2  # the old path still finds the scene


def test_build_resumes_a_set_whose_records_are_of_format_1(tmp_path, tiny_items):
    out = tmp_path / "set"
    _build(tiny_items, out)
    for path in (out / refs.ITEMS_DIR).glob("*.json"):
        record = json.loads(path.read_text())
        del record["format"], record["item"]["size"]
        record["item"]["scene"] = refs.recorded_scene_file(out, {**record, "format": 2})
        path.write_text(json.dumps(record))
    _, events = _build(tiny_items, out)
    assert {event for event, _ in events} == {"skip"}
