"""Benchmarks (``harness bench …``). Every figure is a ratio against a baseline measured in the same run,
because these machines are noisy; absolute times are printed beside them for context only.

Times are the median of ``repeats`` renders after one warm-up render (which compiles the kernels and is
reported separately as ``compile_s``). Benchmarks report; they do not judge: ``harness bench`` exits 0
whatever the numbers (a design goal such as :func:`harness.bench.mitsuba.bench_mitsuba`'s 1.25× is printed
beside them).

Modules: :mod:`~harness.bench.mitsuba` (our plugins against Mitsuba's built-ins), :mod:`~harness.bench.raster`
(rasterizer frame times beside a real OpenGL pipeline's and Mitsuba's on the same mesh),
:mod:`~harness.bench.opengl` (that OpenGL baseline: moderngl on Mesa's llvmpipe, the rasterizer's triangles and
shading), :mod:`~harness.bench.refs` (reference-set build speed per worker count), :mod:`~harness.bench.plans`
(the time minimal render plans save), :mod:`~harness.bench.startup` (each verb's latency in fresh processes
beside the interpreter's start-up, and numba's compile time per kernel with an empty cache).
"""
