"""Our image of a scene as a real pipeline would make it: the shading method, the specular model, and the
conventions of :data:`harness.registry.PIPELINE_CONVENTIONS` (clamps, the viewer, an exponent limit, gating).

A :class:`Frame` is what the rasterizer's visibility buffer says once per scene (each covered pixel's face and
its weights in it, :func:`harness.raster.pipeline.pixel_fragments`), with the shadow rays cast once per set of
points; :func:`render_pipeline` evaluates the model in float64 NumPy wherever a pipeline evaluates it — at the
pixels, the vertices, the centroids — and carries the result to the pixels as that pipeline does. That is cheap
enough (milliseconds per pipeline at 160×120) to identify each factor of a renderer's pipeline by a fit
(:mod:`harness.validate.methods`), where rendering each combination with the rasterizer would explode.

It restates the oracle's model (:mod:`harness.shading.oracle`: its light arrival and specular kernels) with the
conventions as options; with every convention at its standard value it is the oracle, which the tests check
against the rasterizer.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from harness.registry import DEFAULT_SPECULAR_MODEL, STANDARD_CONVENTIONS
from harness.scene import model as m


@dataclass(frozen=True)
class Pipeline:
    """One way to make the image: the seed's shading and how it is applied (a variant of
    :attr:`harness.registry.ShadingMethod.variants` or ``deviations``), the specular model, and one value of
    each convention (:data:`harness.registry.PIPELINE_CONVENTIONS`); ``exponent_limit`` is the largest
    exponent used (None: none), for the materials' n and the spots' exponents alike."""

    shading: str
    variant: str
    model: str = DEFAULT_SPECULAR_MODEL
    clamp: str = STANDARD_CONVENTIONS["clamp"]
    viewer: str = STANDARD_CONVENTIONS["viewer"]
    gating: str = STANDARD_CONVENTIONS["gating"]
    exponent_limit: float | None = None


@dataclass(eq=False)
class Frame:
    """A scene's geometry and visibility buffer, the points where pipelines evaluate the model, and the shadow
    rays from them, cast once."""

    scene: m.Scene
    geometry: object
    fragments: object
    _shadows: dict = field(default_factory=dict, repr=False)
    _points: dict = field(default_factory=dict, repr=False)

    @staticmethod
    def of(scene: m.Scene) -> Frame:
        from harness.raster.camera import projection
        from harness.raster.pipeline import pixel_fragments
        from harness.raster.render import SceneGeometry

        geometry = SceneGeometry.from_scene(scene)
        camera = scene.camera
        fragments = pixel_fragments(geometry.p_world, geometry.faces, projection(camera).world_to_clip,
                                    camera.width, camera.height)
        return Frame(scene, geometry, fragments)

    @functools.cached_property
    def seen_faces(self) -> np.ndarray:
        return np.unique(self.fragments.face)

    @functools.cached_property
    def seen_vertices(self) -> np.ndarray:
        return np.unique(self.geometry.faces[self.fragments.face])

    def points(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, their own normals (face normals at the pixels) and object indices of the points ``name``:
        ``pixels`` (the covered ones), ``vertices`` and ``centroids`` (of the faces some pixel sees); gathered
        once, as every pipeline and light reads them."""
        if name not in self._points:
            g, fr = self.geometry, self.fragments
            if name == "pixels":
                self._points[name] = fr.position, g.face_normal[fr.face], g.face_object[fr.face]
            elif name == "vertices":
                seen = self.seen_vertices
                self._points[name] = g.p_world[seen], g.n_world[seen], g.vertex_object[seen]
            else:
                seen = self.seen_faces
                self._points[name] = g.centroid[seen], g.face_normal[seen], g.face_object[seen]
        return self._points[name]

    def lit_by(self, name: str, k: int) -> np.ndarray:
        """Whether light k reaches each of the points ``name`` (True for a light without shadows): the oracle's
        float64 shadow rays against the scene's triangles, cast once per set."""
        light = self.scene.lights[k]
        p_world = self.points(name)[0]
        if not light.shadows:
            return np.ones(len(p_world), dtype=bool)
        if (name, k) not in self._shadows:
            from harness.shading.oracle import light_at
            from harness.shading.visibility import scene_visibility

            to_light, _, dist = light_at(light, p_world)
            visible = scene_visibility(self.scene, geometry="mesh")(light, p_world, to_light, dist)
            self._shadows[name, k] = np.asarray(visible, dtype=bool)
        return self._shadows[name, k]

    def shadowed_pixels(self) -> np.ndarray:
        """(H, W): the pixels of every face that a shadow touches at a pixel, a vertex or its centroid, where the
        point faces the light (the terminator's own back is no shadow): there the methods place shadows each
        their own way, and a renderer's shadows are judged apart (:mod:`harness.validate.shadows`)."""
        from harness.shading.oracle import light_at

        g, fr = self.geometry, self.fragments
        touched = np.zeros(len(g.faces), dtype=bool)
        for k, light in enumerate(self.scene.lights):
            if not light.shadows:
                continue
            for name in ("pixels", "vertices", "centroids"):
                p, n, _ = self.points(name)
                to_light = light_at(light, p)[0]
                blocked = ~self.lit_by(name, k) & (np.einsum("ij,ij->i", n, to_light) > 0)
                if name == "pixels":
                    touched[fr.face[blocked]] = True
                elif name == "centroids":
                    touched[self.seen_faces[blocked]] = True
                else:
                    vertex_blocked = np.zeros(len(g.p_world), dtype=bool)
                    vertex_blocked[self.seen_vertices[blocked]] = True
                    touched |= vertex_blocked[g.faces].any(axis=1)
        out = np.zeros(fr.shape[0] * fr.shape[1], dtype=bool)
        out[fr.pixels] = touched[fr.face]
        return out.reshape(fr.shape)


def _limited(scene: m.Scene, limit: float | None, model: str) -> tuple[list[m.Material], tuple[m.Light, ...]]:
    """Each object's material with ``model`` and n ≤ ``limit``; the lights with spot exponents ≤ ``limit``."""
    materials = []
    for obj in scene.objects:
        material = scene.material_of(obj)
        n = material.n if limit is None else min(material.n, limit)
        materials.append(dataclasses.replace(material, model=model, n=n))
    lights = tuple(dataclasses.replace(light, exponent=min(light.exponent, limit))
                   if limit is not None and isinstance(light, m.SpotLight) else light for light in scene.lights)
    return materials, lights


def shade(frame: Frame, pipeline: Pipeline, points: str, n_world: np.ndarray) -> np.ndarray:
    """The colour (N, 3) at the frame's ``points`` (:meth:`Frame.points`) with normals ``n_world`` (normalised
    here), as ``pipeline`` evaluates the model there: its specular model, exponent limit, viewer, gating, then
    its clamp of the terms."""
    from harness.shading.oracle import arriving, light_at, specular_factor

    scene = frame.scene
    materials, lights = _limited(scene, pipeline.exponent_limit, pipeline.model)
    p_world, _, objects = frame.points(points)
    p = np.asarray(p_world, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = n_world / np.linalg.norm(n_world, axis=-1, keepdims=True)
    if pipeline.viewer == "infinite":  # OpenGL's default: V = (0, 0, 1) in eye space, the camera's backward axis
        camera = scene.camera
        backward = np.asarray(camera.origin, dtype=np.float64) - np.asarray(camera.target, dtype=np.float64)
        view = np.broadcast_to(backward / np.linalg.norm(backward), p.shape)
    else:
        view = np.asarray(scene.camera.origin, dtype=np.float64) - p
        view = view / np.linalg.norm(view, axis=-1, keepdims=True)
    ka = np.array([materials[o].ka for o in range(len(materials))], dtype=np.float64)
    kd = np.array([materials[o].kd for o in range(len(materials))], dtype=np.float64)
    ks = np.array([materials[o].ks for o in range(len(materials))], dtype=np.float64)
    lit_colour = ka[objects] * np.asarray(scene.ambient, dtype=np.float64)
    specular = np.zeros(p.shape)
    for k, light in enumerate(lights):
        to_light, intensity, _ = light_at(light, p)
        cos_theta = np.einsum("ij,ij->i", normal, to_light)
        reaches = frame.lit_by(points, k)
        lit = (cos_theta > 0) & reaches
        spec = np.zeros(len(p))
        for o, material in enumerate(materials):
            sel = objects == o
            if sel.any():
                spec[sel] = specular_factor(material, normal[sel], to_light[sel], view[sel], cos_theta[sel])
        gate = lit if pipeline.gating == "gated" else reaches & np.isfinite(cos_theta)
        lit_colour = lit_colour + arriving(lit, intensity, kd[objects] * cos_theta[:, None])
        specular = specular + arriving(gate, intensity, ks[objects] * spec[:, None])
    colour = np.nan_to_num(lit_colour)
    specular = np.nan_to_num(specular)
    if pipeline.clamp == "terms":
        return np.clip(colour, 0.0, 1.0) + np.clip(specular, 0.0, 1.0)
    if pipeline.clamp == "diffuse":
        return np.clip(colour, 0.0, 1.0) + specular
    if pipeline.clamp == "sum":
        return np.clip(colour + specular, 0.0, 1.0)
    return colour + specular


def render_pipeline(frame: Frame, pipeline: Pipeline) -> np.ndarray:
    """Our (H, W, 3) float64 image of the frame's scene made by ``pipeline`` (module docstring): one sample per
    pixel centre, the background black."""
    g, fr = frame.geometry, frame.fragments
    corners = g.faces[fr.face]  # (P, 3) vertex indices of each pixel's face
    weights = fr.screen if pipeline.variant == "screen" else fr.perspective
    if pipeline.shading == "phong":
        colour = shade(frame, pipeline, "pixels", np.einsum("pv,pvk->pk", weights, g.n_world[corners]))
    elif pipeline.variant == "per pixel":
        colour = shade(frame, pipeline, "pixels", g.face_normal[fr.face])
    elif pipeline.variant == "centroid":
        per_face = np.zeros((len(g.faces), 3))
        per_face[frame.seen_faces] = shade(frame, pipeline, "centroids", frame.points("centroids")[1])
        colour = per_face[fr.face]
    else:  # the model at the vertices: Gouraud interpolates it, provoking-vertex flat takes one corner's
        per_vertex = np.zeros((len(g.p_world), 3))
        per_vertex[frame.seen_vertices] = shade(frame, pipeline, "vertices", frame.points("vertices")[1])
        if pipeline.shading == "gouraud":
            colour = np.einsum("pv,pvk->pk", weights, per_vertex[corners])
        else:
            colour = per_vertex[corners[:, PROVOKING_CORNER[pipeline.variant]]]
    height, width = fr.shape
    image = np.zeros((height * width, 3))
    image[fr.pixels] = colour
    return image.reshape(height, width, 3)


#: The corner of each triangle (as exported) whose colour provoking-vertex flat shading gives it.
PROVOKING_CORNER = {"provoking first": 0, "provoking last": 2}
