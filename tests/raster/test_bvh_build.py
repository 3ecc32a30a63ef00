"""The BVH builder's scalar-loop sort and splits are NumPy's: the same hierarchy as a NumPy build of it."""

import numpy as np
import pytest

from harness.raster.shadows import _LEAF, build_bvh


def _numpy_bvh(tri: np.ndarray):
    """The hierarchy built with NumPy's own stable argsort and argmax, node for node in the builder's order
    (whose scalar min and max skip NaN, as np.fmin and np.fmax do)."""
    tri_min, tri_max, centroid = tri.min(axis=1), tri.max(axis=1), tri.mean(axis=1)
    n = len(tri)
    order = np.arange(n)
    box_min, box_max, first, count = [None] * (2 * n + 1), [None] * (2 * n + 1), [0] * (2 * n + 1), [0] * (2 * n + 1)
    todo, n_nodes = [(0, 0, n)], 1
    while todo:
        node, start, stop = todo.pop()
        part = order[start:stop]
        box_min[node], box_max[node] = np.fmin.reduce(tri_min[part]), np.fmax.reduce(tri_max[part])
        extent = np.fmax.reduce(centroid[part]) - np.fmin.reduce(centroid[part])
        axis = int(np.argmax(extent))
        if stop - start <= _LEAF or extent[axis] <= 0.0:
            first[node], count[node] = start, stop - start
            continue
        order[start:stop] = part[np.argsort(centroid[part, axis], kind="stable")]
        mid = (start + stop) // 2
        first[node] = n_nodes
        todo += [(n_nodes, start, mid), (n_nodes + 1, mid, stop)]
        n_nodes += 2
    return (np.array(box_min[:n_nodes]), np.array(box_max[:n_nodes]), np.array(first[:n_nodes]),
            np.array(count[:n_nodes]), tri[order][:, 0])


@pytest.mark.parametrize("case", ["one", "few", "random", "ties", "inf_and_nan"])
def test_bvh_is_the_numpy_build_of_the_same_splits(case):
    rng = np.random.default_rng(7)
    n = {"one": 1, "few": 9, "random": 3000, "ties": 3000, "inf_and_nan": 500}[case]
    p = rng.random((n + 2, 3))
    if case == "ties":  # equal centroids: the stable order decides
        p = np.round(p, 1)
    faces = rng.integers(0, n + 2, (n, 3))
    if case == "inf_and_nan":
        p[5], p[9, 1] = np.inf, np.nan
    bvh = build_bvh(p, faces)
    with np.errstate(invalid="ignore"):
        expected = _numpy_bvh(p[faces])
    for got, want in zip((bvh.box_min, bvh.box_max, bvh.first, bvh.count, bvh.v0), expected, strict=True):
        np.testing.assert_array_equal(got, want)
