"""A real OpenGL baseline for the rasterizer: the same triangles, the same shading, drawn by Mesa's llvmpipe.

:func:`open_pipeline` creates a headless OpenGL 4.5 core context through EGL (moderngl, an optional
dependency: ``pip install moderngl``; Debian's ``libegl1`` and ``libgl1-mesa-dri`` provide EGL and llvmpipe),
uploads a scene's triangles once (:meth:`harness.raster.render.SceneGeometry.from_scene`: the rasterizer's own
triangulation, in world space, float32) and draws them into an RGBA32F colour renderbuffer with a 24-bit
depth buffer at the scene's size (depth test ``<``, no culling, no blending, one sample per pixel, black
background). What is missing is not an error: :func:`open_pipeline` and :func:`time_frames` return ``None``
and a reason (:func:`unavailable` says it once per process).

The shading is the rasterizer's (:mod:`harness.raster.shaders`, :mod:`harness.shading.oracle`), in float32 GLSL
with the same careful forms (1 − cos α = |R − V|²/2, cosⁿ = exp(n·log1p(−(1 − cos))), the spot cone's
1 − cos ψ = |axis + L|²/2 against :func:`harness.registry.cone_edge`); V from the camera origin, each object
with its material (ka, kd, ks, n, Phong or Blinn-Phong specular), ambient ka·Ia. The shaders are written for
the scene's lights (one call per light, its kind fixed), as a program for one scene is: the same arithmetic
as a loop over the lights, bit for bit, which llvmpipe runs 2–3× slower (:mod:`harness.bench.glsl`):

- ``flat``: one colour per face, the model at the face's centroid with its oriented unit face normal (the
  rasterizer's :class:`SceneGeometry` centroid and face_normal), evaluated by the vertex shader at each face's
  provoking vertex (OpenGL's default, the last; :func:`flat_layout`) and passed as a ``flat`` varying;
- ``gouraud``: the model per vertex in the vertex shader (vertex normal, V from the vertex), the colour
  interpolated;
- ``phong``: the normal and the position interpolated, the model per fragment (the normal renormalised).

``interp`` is the rasterizer's: ``"screen"`` (its default, the seed's scanline formulas) interpolates Gouraud's
colour and Phong's normal linearly in screen space, ``"perspective"`` perspective-correctly; the position is
always perspective-correct. Screen-linear varyings are made from perspective-correct ones (q·w and w,
divided per fragment), not with GLSL's ``noperspective``: Mesa 22.3's clipper gives NaN with that qualifier
where a triangle is clipped against two frustum planes (see examples/moderngl_renderer.py).

Lights: point, spot and directional lights (up to :data:`MAX_LIGHTS`) with the scene's attenuation. Lights
with ``shadows = true`` are refused (:class:`harness.errors.ParameterError`): there are no shadow rays here,
and an image without the shadows would not be the same frame. Pixel (i, j), row 0 at the top, is OpenGL's
window pixel (i, H − 1 − j); the projection is the rasterizer's (:func:`harness.raster.camera.projection`)
with its NDC depth mapped from [0, 1] to OpenGL's [−1, 1].

Timing (:meth:`GLPipeline.time`): the mesh is uploaded once, indexed, outside the timing, and the program
compiled once. A frame (:data:`FRAME`) clears colour and depth, makes one indexed draw call per object
(``glDrawElements``; the bench's sphere is one), and reads the RGB float image back into a NumPy array
(``glReadPixels``, which waits for the draw as ``glFinish`` would; the rasterizer returns its image in memory,
so the read-back belongs to a fair frame); ``warmup`` frames first (shader compilation, llvmpipe's JIT), then
the median of ``repeats`` frames in ms. llvmpipe draws with ``LP_NUM_THREADS`` threads (default: one per
core); its vertex stage runs on the calling thread.
"""

from __future__ import annotations

import functools
import statistics
import time
from dataclasses import dataclass

import numpy as np

from harness.bench import glsl
from harness.bench.glsl import DIRECTIONAL, GL_VERSION, MAX_LIGHTS, MODEL_CODES, POINT, SPOT
from harness.errors import ParameterError
from harness.raster.camera import projection
from harness.raster.render import SceneGeometry
from harness.registry import INTERPOLATIONS, SHADINGS, cone_edge, kernel_for
from harness.scene import model as m

#: What one timed frame does (:meth:`GLPipeline.frame`).
FRAME = ("clear colour and depth, one indexed draw call per object (glDrawElements), read the RGB float image "
         "back (glReadPixels, which waits for the draw)")
#: How to get the baseline where it is missing.
INSTALL_HINT = "pip install moderngl; apt install libegl1 libgl1-mesa-dri"

# -- the scene as uniforms -------------------------------------------------------------------------------------

def gl_world_to_clip(camera: m.Camera) -> np.ndarray:
    """The rasterizer's world-to-clip matrix (4, 4) with OpenGL's depth: NDC z = 2·z_rasterizer − 1.

    The rasterizer's clip space has 0 <= Z <= W (:mod:`harness.raster.camera`); OpenGL's −W <= Z <= W, so the
    Z row becomes 2·Z − W. X and Y (NDC x right, y up) are OpenGL's already.
    """
    clip = projection(camera).world_to_clip.copy()
    clip[2] = 2.0 * clip[2] - clip[3]
    return clip


def light_uniforms(lights: tuple[m.Light, ...]) -> dict[str, list]:
    """The lights as the shaders' uniform arrays (padded to :data:`MAX_LIGHTS`); ``type`` (the first ``count``)
    chooses the shaders' code (:func:`harness.bench.glsl.sources`).

    Raises
    ------
    harness.errors.ParameterError
        (``scene``) for more than :data:`MAX_LIGHTS` lights or a light with ``shadows = true``.
    """
    if len(lights) > MAX_LIGHTS:
        raise ParameterError("scene", f"the OpenGL baseline draws at most {MAX_LIGHTS} lights, got {len(lights)}")
    out = {"type": [], "position": [], "direction": [], "Ip": [], "attenuation": [], "cone_edge": [],
           "exponent": []}
    for k, light in enumerate(lights):
        if light.shadows:
            raise ParameterError("scene", f"lights[{k}] casts shadows; the OpenGL baseline has no shadow rays, "
                                          "so its frame would not be the same image (switch the shadows off)")
        if isinstance(light, m.DirectionalLight):
            kind, position, attenuation = DIRECTIONAL, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)
            direction = -np.asarray(light.direction, dtype=np.float64)
        elif isinstance(light, m.PointLight):  # spot lights are point lights with a cone
            kind = SPOT if isinstance(light, m.SpotLight) else POINT
            position, attenuation = light.position, light.attenuation
            direction = np.asarray(light.direction if kind == SPOT else (0.0, 0.0, 0.0), dtype=np.float64)
        else:
            raise ParameterError("scene", f"lights[{k}]: the OpenGL baseline draws point, spot and directional "
                                          f"lights, not {type(light).__name__}")
        length = float(np.linalg.norm(direction))
        out["type"].append(kind)
        out["position"].append(tuple(map(float, position)))
        out["direction"].append(tuple(map(float, direction / length)) if length > 0 else (0.0, 0.0, 0.0))
        out["Ip"].append(tuple(map(float, light.intensity)))
        out["attenuation"].append(tuple(map(float, attenuation)))
        out["cone_edge"].append(cone_edge(light.cutoff) if kind == SPOT else 2.0)
        out["exponent"].append(float(light.exponent) if kind == SPOT else 0.0)
    pad = MAX_LIGHTS - len(lights)
    out["type"] += [0] * pad
    for name in ("position", "direction", "Ip", "attenuation"):
        out[name] += [(0.0, 0.0, 0.0)] * pad
    for name in ("cone_edge", "exponent"):
        out[name] += [0.0] * pad
    out["count"] = len(lights)
    return out


def flat_layout(geometry: SceneGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Indexed vertices for flat shading through OpenGL's provoking vertex: (vertices (N, 9) float32: position,
    centroid, face normal; indices (F, 3) int32).

    A ``flat`` varying takes its value from each triangle's provoking vertex, the last one by OpenGL's default
    (``GL_LAST_VERTEX_CONVENTION``); the other two corners contribute only their position. So each face gets a
    vertex of its own as its last corner, carrying its centroid and normal, and shares the others: a mesh
    vertex serves as the provoking vertex of one of the faces around it (matched greedily, corner by corner,
    until no face finds a free one), a face left without one gets a copy of its first corner. A UV sphere
    needs about F vertices, a third of the 3F that unshared corners take; each face is rotated (its winding
    kept) so that its provoking corner comes last. Unmatched mesh vertices carry a zero normal (ambient).
    What it saves on llvmpipe is memory, not time: measured, its vertex stage takes as long as with 3F
    unshared corners (it seems to shade a shared vertex again once it has left its small vertex cache).
    """
    faces, n_vertices = geometry.faces, len(geometry.p_world)
    owner = np.full(n_vertices, -1, np.int64)  # the face a mesh vertex is the provoking vertex of
    corner = np.full(len(faces), -1, np.int64)  # each face's provoking corner
    progress = True
    while progress:
        progress = False
        for c in range(3):
            waiting = np.flatnonzero(corner < 0)
            vertex = faces[waiting, c]
            free = owner[vertex] < 0
            vertex, first = np.unique(vertex[free], return_index=True)  # one face per vertex and round
            claimed = waiting[free][first]
            owner[vertex], corner[claimed] = claimed, c
            progress |= len(claimed) > 0
    unmatched = np.flatnonzero(corner < 0)
    indices = faces.copy()
    indices[unmatched, 0] = n_vertices + np.arange(len(unmatched))
    corner[unmatched] = 0
    position = np.vstack([geometry.p_world, geometry.p_world[faces[unmatched, 0]]])
    per_face = np.hstack([geometry.centroid, geometry.face_normal])
    face_of = np.concatenate([owner, unmatched])
    data = np.zeros((len(position), 6))
    data[face_of >= 0] = per_face[face_of[face_of >= 0]]
    rotation = (corner[:, None] + np.array([1, 2, 3])) % 3  # the provoking corner last, the cyclic order kept
    indices = np.take_along_axis(indices, rotation, axis=1)
    return np.hstack([position, data]).astype("f4"), indices.astype("i4")


def _set(program, name: str, value) -> None:
    """Set a uniform the compiler kept (an unused one is optimised away, an array cut after its last element
    in use: a list ``value`` is cut to the same length)."""
    if name not in program:
        return
    uniform = program[name]
    if isinstance(value, list):
        value = value[:uniform.array_length] if uniform.array_length > 1 else value[0]
    uniform.value = value


# -- the context -----------------------------------------------------------------------------------------------

def _create_context():
    """(context, None) or (None, why not)."""
    try:
        import moderngl
    except ImportError:
        return None, f"not installed ({INSTALL_HINT})"
    try:
        return moderngl.create_standalone_context(backend="egl", require=GL_VERSION), None
    except Exception as exc:  # glcontext raises plain Exceptions carrying the EGL error
        cause = " ".join(str(exc).split()) or type(exc).__name__
        version = f"{GL_VERSION // 100}.{GL_VERSION // 10 % 10}"
        return None, f"no OpenGL {version} context through EGL ({cause}; {INSTALL_HINT})"


@functools.lru_cache(maxsize=1)
def _probe() -> tuple[str | None, str | None]:
    ctx, reason = _create_context()
    if ctx is None:
        return None, reason
    try:
        return ctx.info["GL_RENDERER"], None
    finally:
        ctx.release()


def unavailable() -> str | None:
    """Why there is no OpenGL baseline here (e.g. ``"not installed (pip install moderngl; …)"``), or None.

    Probed once per process by creating (and releasing) a context.
    """
    return _probe()[1]


def renderer() -> str | None:
    """The renderer string OpenGL reports (``GL_RENDERER``, e.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"``), or
    None where there is no context."""
    return _probe()[0]


@dataclass
class _Draw:
    vao: object
    first: int
    count: int
    material: m.Material
    #: The material's specular model as the ``specular_model`` uniform (looked up once, at upload).
    model_code: int


class GLPipeline:
    """One scene uploaded to one OpenGL context; build with :func:`open_pipeline`, release with :meth:`close`
    (or use it as a context manager).

    Attributes
    ----------
    renderer : str
        ``GL_RENDERER`` of the context.
    width, height : int
        The framebuffer's size (the scene camera's).
    """

    def __init__(self, ctx, scene: m.Scene, interp: str, shadings=SHADINGS):
        self._ctx = ctx
        self._interp = interp
        self.renderer = ctx.info["GL_RENDERER"]
        camera = scene.camera
        self.width, self.height = camera.width, camera.height
        self._lights = light_uniforms(scene.lights)
        self._scene = scene
        self._world_to_clip = tuple(gl_world_to_clip(camera).T.ravel())  # column-major, as GL_FALSE wants
        self._programs: dict[str, object] = {}
        self._draws: dict[str, list[_Draw]] = {}
        self._buffers = []
        self._indexed = None
        self._geometry = SceneGeometry.from_scene(scene)
        self.triangles = len(self._geometry.faces)
        with ctx:  # every call makes its context current: several pipelines may be open at once
            self._colour = ctx.renderbuffer((self.width, self.height), 4, dtype="f4")
            self._depth = ctx.depth_renderbuffer((self.width, self.height))
            self._fbo = ctx.framebuffer(color_attachments=[self._colour], depth_attachment=self._depth)
        for shading in shadings:
            self.upload(shading)

    def upload(self, shading: str) -> None:
        """Compile ``shading``'s shaders and upload its vertex data (done once; :meth:`frame` does it for a
        shading not uploaded yet, so time a frame only after one untimed frame)."""
        _check_shading(shading)
        if shading not in self._programs:
            with self._ctx:
                self._upload(shading)

    def _buffer(self, array: np.ndarray):
        buffer = self._ctx.buffer(np.ascontiguousarray(array).tobytes())
        self._buffers.append(buffer)
        return buffer

    def _upload(self, shading: str) -> None:
        ctx, geometry = self._ctx, self._geometry
        light_kinds = self._lights["type"][:self._lights["count"]]
        program = ctx.program(**glsl.sources(shading, self._interp, light_kinds))
        self._programs[shading] = program
        _set(program, "world_to_clip", self._world_to_clip)
        _set(program, "eye", tuple(map(float, self._scene.camera.origin)))
        _set(program, "Ia", tuple(map(float, self._scene.ambient)))
        for name in ("position", "direction", "Ip", "attenuation", "cone_edge", "exponent"):
            _set(program, f"light_{name}", self._lights[name])
        faces = geometry.faces
        if not len(faces):  # nothing to draw: a frame is the clear and the read-back
            self._draws[shading] = []
            return
        if shading == "flat":
            vertices, indices = flat_layout(geometry)
            vbo, ibo = self._buffer(vertices), self._buffer(indices)
            attributes = ("in_position", "in_centroid", "in_face_normal")
        else:
            if self._indexed is None:  # Gouraud and Phong draw the same shared vertices
                self._indexed = (self._buffer(np.hstack([geometry.p_world, geometry.n_world]).astype("f4")),
                                 self._buffer(faces.astype("i4")))
            vbo, ibo = self._indexed
            attributes = ("in_position", "in_normal")
        # The compiler drops an attribute the shading does not read (the position without lights): skip it.
        names = [name for name in attributes if name in program]
        layout = " ".join("3f" if name in names else "12x" for name in attributes)
        vao = ctx.vertex_array(program, [(vbo, layout, *names)], index_buffer=ibo, index_element_size=4)
        self._buffers.append(vao)
        # SceneGeometry concatenates the objects in order: each object's faces are one contiguous run.
        bounds = np.searchsorted(geometry.face_object, np.arange(len(self._scene.objects) + 1))
        self._draws[shading] = []
        for obj, start, stop in zip(self._scene.objects, bounds[:-1], bounds[1:], strict=True):
            if stop > start:
                material = self._scene.materials[obj.material]
                code = kernel_for("the OpenGL baseline", MODEL_CODES, material.model)
                self._draws[shading].append(_Draw(vao, 3 * int(start), 3 * int(stop - start), material, code))

    def _draw(self, shading: str) -> None:
        ctx, program = self._ctx, self._programs[shading]
        self._fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.disable(ctx.CULL_FACE | ctx.BLEND)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        self._fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        for draw in self._draws[shading]:
            material = draw.material
            for name in ("ka", "kd", "ks"):
                _set(program, name, tuple(map(float, getattr(material, name))))
            _set(program, "shininess", float(material.n))
            _set(program, "specular_model", draw.model_code)
            draw.vao.render(mode=ctx.TRIANGLES, vertices=draw.count, first=draw.first)

    def draw_calls(self, shading: str) -> int:
        """Draw calls in a frame of ``shading``: one per object with triangles (uploaded by then)."""
        return len(self._draws[shading])

    def _read(self) -> np.ndarray:
        raw = self._fbo.read(components=3, dtype="f4")
        return np.frombuffer(raw, dtype=np.float32).reshape(self.height, self.width, 3)[::-1]

    def frame(self, shading: str) -> np.ndarray:
        """One frame: clear, draw, read back; the (H, W, 3) float32 image, row 0 at the top (a read-only view)."""
        self.upload(shading)
        with self._ctx:
            self._draw(shading)
            return self._read()

    def render(self, shading: str) -> np.ndarray:
        """:meth:`frame` as a contiguous, writable array."""
        return np.array(self.frame(shading))

    def time(self, shading: str, repeats: int = 5, warmup: int = 2) -> dict:
        """Frame times of ``shading``: ``warmup`` untimed frames, then ``repeats`` timed ones.

        Returns dict(ms (median), ms_min, repeats, warmup, renderer, triangles).
        """
        self.upload(shading)
        if repeats < 1:
            raise ParameterError("repeats", f"must be >= 1, got {repeats}")
        for _ in range(max(warmup, 0)):
            self.frame(shading)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            self.frame(shading)
            times.append(time.perf_counter() - start)
        return {"ms": 1000 * statistics.median(times), "ms_min": 1000 * min(times), "repeats": repeats,
                "warmup": warmup, "renderer": self.renderer, "triangles": self.triangles}

    def close(self) -> None:
        """Release the buffers, programs and the context (a second call does nothing)."""
        if self._ctx is None:
            return
        with self._ctx:
            for resource in [*self._buffers, *self._programs.values(), self._fbo, self._colour, self._depth]:
                resource.release()
        self._buffers, self._programs, self._draws = [], {}, {}
        self._ctx.release()
        self._ctx = None

    def __enter__(self) -> GLPipeline:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_shading(shading: str) -> None:
    if shading not in SHADINGS:
        raise ParameterError("shading", f"must be one of {', '.join(SHADINGS)}", value=repr(shading))


def open_pipeline(scene: m.Scene, *, interp: str = "screen", shadings=SHADINGS) -> tuple[GLPipeline | None,
                                                                                         str | None]:
    """``(pipeline, None)`` with ``scene`` uploaded for ``shadings`` (others are uploaded when first drawn), or
    ``(None, reason)`` where OpenGL is not available here.

    Raises
    ------
    harness.errors.ParameterError
        For a scene the baseline cannot draw as the rasterizer does (:func:`light_uniforms`) or a bad ``interp``.
    """
    if interp not in INTERPOLATIONS:
        raise ParameterError("interp", f"must be one of {', '.join(INTERPOLATIONS)}", value=repr(interp))
    for shading in shadings:
        _check_shading(shading)
    light_uniforms(scene.lights)  # refuse before creating a context
    ctx, reason = _create_context()
    if ctx is None:
        return None, reason
    try:
        return GLPipeline(ctx, scene, interp, shadings), None
    except BaseException:
        ctx.release()
        raise


def time_frames(scene: m.Scene, shadings=SHADINGS, *, repeats: int = 5, warmup: int = 2,
                interp: str = "screen") -> tuple[dict[str, dict] | None, str | None]:
    """``({shading: GLPipeline.time(...)}, None)`` for each of ``shadings``, or ``(None, reason)`` where OpenGL
    is not available here."""
    pipeline, reason = open_pipeline(scene, interp=interp, shadings=shadings)
    if pipeline is None:
        return None, reason
    with pipeline:
        return {shading: pipeline.time(shading, repeats, warmup) for shading in shadings}, None


def render_image(scene: m.Scene, shading: str = "phong", *, interp: str = "screen") -> tuple[np.ndarray | None,
                                                                                            str | None]:
    """``(image, None)``: one OpenGL frame of ``scene`` ((H, W, 3) float32, row 0 at the top), or
    ``(None, reason)`` where OpenGL is not available here."""
    pipeline, reason = open_pipeline(scene, interp=interp, shadings=(shading,))
    if pipeline is None:
        return None, reason
    with pipeline:
        return pipeline.render(shading), None


__all__ = ["FRAME", "GLPipeline", "INSTALL_HINT", "MAX_LIGHTS", "flat_layout", "gl_world_to_clip", "light_uniforms",
           "open_pipeline", "render_image", "renderer", "time_frames", "unavailable"]
