"""`bench_refs`: images per minute for each worker count, on the same items, and the scaling between them."""

from __future__ import annotations

import pytest

from harness.bench.refs import bench_refs


def test_bench_reports_images_per_minute_of_each_worker_count(tiny_scenes):
    report = bench_refs(tiny_scenes, workers=(1, 2))
    assert report["items"] == 2 * len(tiny_scenes)
    assert [run["workers"] for run in report["runs"]] == [1, 2]
    for run in report["runs"]:
        assert run["seconds"] > 0
        # Rounded to 2 decimals from the unrounded time: agrees with the rounded seconds to 0.1 %.
        assert run["images_per_minute"] == pytest.approx(60 * report["items"] / run["seconds"], rel=1e-3)
    first, last = report["runs"][0], report["runs"][-1]
    assert first["speedup"] == 1.0
    scaling = last["images_per_minute"] / first["images_per_minute"]
    assert report["scaling"] == pytest.approx(scaling, abs=1e-3)


@pytest.mark.parametrize(("options", "parameter"), [
    ({"workers": ()}, "workers"), ({"workers": (0, 2)}, "workers"), ({"repeat": 0}, "repeat"),
])
def test_bench_refuses_bad_options(tiny_scenes, options, parameter):
    with pytest.raises(ValueError, match=parameter):
        bench_refs(tiny_scenes, **options)


def test_bench_refuses_no_scenes():
    with pytest.raises(ValueError, match="scenes"):
        bench_refs([])
