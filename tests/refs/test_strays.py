"""Temporaries that killed processes leave in a set (``.NAME.XXXXXXXX.tmp``): a build removes them, verify
reports them, and neither touches those of a build that is running."""

from __future__ import annotations

import pytest

from harness import refs
from harness.errors import UserError
from harness.refs.lock import build_lock


def _plant_strays(out) -> list[str]:
    """What SIGKILL in the middle of writing an image and a record leaves: one temporary in each folder."""
    image = out / ".diffuse_sphere.exr.a1b2c3d4.tmp"
    record = out / refs.ITEMS_DIR / ".diffuse_sphere.json.e5f6g7h8.tmp"
    image.write_bytes(b"\0" * 1000)
    record.write_text('{"item": ')
    return [image.name, f"{refs.ITEMS_DIR}/{record.name}"]


def test_build_removes_the_stray_temporaries_of_the_set_it_resumes(tmp_path, tiny_items):
    out = tmp_path / "set"
    refs.build(tiny_items, out)
    _plant_strays(out)
    refs.build(tiny_items, out)
    assert refs.strays(out) == []
    assert refs.verify(out)[1] == []


def test_verify_reports_each_stray_temporary(tmp_path, tiny_items):
    out = tmp_path / "set"
    refs.build(tiny_items, out)
    planted = _plant_strays(out)
    problems = refs.verify(out)[1]
    assert sorted((p.file, p.kind) for p in problems) == sorted((name, "stray") for name in planted)
    assert "1000 bytes" in next(p.detail for p in problems if p.file == planted[0])


def test_verify_leaves_out_the_temporaries_of_a_build_in_progress(tmp_path, tiny_items):
    out = tmp_path / "set"
    refs.build(tiny_items, out)
    _plant_strays(out)
    with build_lock(out):  # a build is writing the set: its temporaries are its writes in progress
        assert refs.verify(out)[1] == []


def test_second_build_of_a_set_being_built_is_refused_naming_the_set(tmp_path, tiny_items):
    out = tmp_path / "set"
    refs.build(tiny_items, out)
    planted = _plant_strays(out)
    with build_lock(out), pytest.raises(UserError, match="another `harness refs build` is writing"):
        refs.build(tiny_items, out)
    assert sorted(str(p.relative_to(out)) for p in refs.strays(out)) == sorted(planted)  # left alone
