"""Which shading method an image was made with: our rasterizer renders every candidate, the nearest one wins.

A renderer's "Gouraud" mode may light every pixel (it interpolates normals, as Phong shading does), its flat mode
may light every pixel with the face normal, its specular term may be Blinn-Phong's. Pass/fail against the
reference does not say so; comparing with each candidate method does. The candidates (:func:`candidates`):

- ``flat``: one value per triangle, the model at its centroid (the seed's flat shading);
- ``flat, per pixel``: every pixel lit with its triangle's face normal (what a fragment shader with a flat
  normal does);
- ``gouraud, screen`` and ``gouraud, perspective``: the model at the vertices, interpolated linearly on the
  screen (the seed's scanlines) or on the surface (perspective-correct, as GPUs do by default);
- ``phong, screen`` and ``phong, perspective``: interpolated normals, the model per pixel;
- each again with every other specular model of :mod:`harness.registry` (Blinn-Phong for a Phong scene, Phong
  for a Blinn-Phong one), named e.g. ``phong, perspective, blinn-phong`` (most visible per pixel, but a Gouraud
  or flat image made with the other term matches it too).

Distances are RMS differences over the reference's interior (silhouettes left out: every rasterizer decides
edge pixels its own way), after the image's display transform, leaving out the :data:`TRIM_SHARE` of pixels
that differ most: inside one object a surface may hide another part of it (the teapot's spout and handle), and
the pixels along such an edge are decided by visibility, not by shading. Ties (a plane, whose face and vertex
normals coincide, renders alike per pixel in every method) go to the asked method, then in the order of
:func:`candidates`. :func:`identify` names the nearest candidate and
says whether it contradicts the asked mode: only when the nearest *matches* (it is no further from the image
than the display's rounding: the image is that method, up to how it was stored), is at most
:data:`CLEARLY_BETTER` × the distance of the best candidate of the asked method (the right shading method and
specular model), and the gain exceeds the display's rounding. An image that is merely nearer to another method
(a wrong exponent n/4 resembles Blinn-Phong's lobe, which is about four times wider) is not called that method:
it fails the thresholds instead. Candidates that render alike for the scene (a plane under a directional light,
ks = 0 ...) never contradict each other.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from harness.registry import DEFAULT_SPECULAR_MODEL, SHADING_METHODS, SHADINGS, specular_model, specular_models
from harness.scene import model as m
from harness.scene.geometry import TriangleMesh

#: The nearest candidate contradicts the asked method when at most this share of the asked method's distance.
CLEARLY_BETTER = 0.5
#: The share of the compared pixels with the largest differences left out of each distance (module docstring).
TRIM_SHARE = 0.02


@dataclass(frozen=True)
class Candidate:
    """A way to shade: the seed's shading (``flat``, ``gouraud``, ``phong``), how it is applied, the specular
    model."""

    shading: str
    variant: str  # "centroid" or "per pixel" for flat, an interpolation for gouraud and phong
    model: str

    def name(self, scene_model: str) -> str:
        base = f"{self.shading}, {self.variant}" if self.variant != "centroid" else self.shading
        return base if self.model == scene_model else f"{base}, {self.model}"


def scene_model(scene: m.Scene) -> str:
    """The specular model of the scene's materials ("phong" when they mix: the seed's)."""
    models = {scene.material_of(obj).model for obj in scene.objects}
    return models.pop() if len(models) == 1 else DEFAULT_SPECULAR_MODEL


def candidates(scene: m.Scene) -> list[Candidate]:
    """Every candidate method for ``scene`` (module docstring), the scene's own specular model first."""
    own = scene_model(scene)
    # The most per-pixel methods first: ties go to them (module docstring).
    base = [Candidate(name, variant, own) for name in reversed(SHADINGS) for variant in SHADING_METHODS[name].variants]
    return base + [dataclasses.replace(c, model=other) for other in specular_models() if other != own for c in base]


def trimmed_rms(image: np.ndarray, candidate: np.ndarray, mask: np.ndarray) -> float:
    """RMS of the per-pixel difference (largest over RGB) over ``mask``, without the largest :data:`TRIM_SHARE`."""
    if not mask.any():
        return 0.0
    error = np.sort(np.abs(image[mask] - candidate[mask]).max(axis=-1))
    kept = error[:max(1, int(np.ceil(len(error) * (1 - TRIM_SHARE))))]
    return float(np.sqrt(np.mean(kept**2)))


def _face_normal_meshes(scene: m.Scene) -> list[TriangleMesh]:
    """Each object's triangles with every vertex carrying its face's normal, oriented as flat shading's (the
    rasterizer's own face normals)."""
    from harness.raster.render import SceneGeometry

    geometry = SceneGeometry.from_scene(scene)
    meshes = []
    for index in range(len(scene.objects)):
        faces = geometry.face_object == index
        corners = geometry.p_world[geometry.faces[faces]].reshape(-1, 3)
        meshes.append(TriangleMesh(corners, np.arange(len(corners)).reshape(-1, 3),
                                   np.repeat(geometry.face_normal[faces], 3, axis=0)))
    return meshes


def render_candidate(scene: m.Scene, candidate: Candidate) -> np.ndarray:
    """Our rasterizer's image (H, W, 3) float64 of ``scene`` shaded as ``candidate``."""
    from harness.raster import render

    shaded = scene.with_specular_model(candidate.model) if candidate.model != scene_model(scene) else scene
    if candidate.shading == "flat" and candidate.variant == "per pixel":
        result = render(shaded, shading="phong", meshes=_face_normal_meshes(scene))
    elif candidate.shading == "flat":
        result = render(shaded, shading="flat")
    else:
        result = render(shaded, shading=candidate.shading, interp=candidate.variant)
    return result.rgb.astype(np.float64)


@dataclass
class Identification:
    """The nearest candidate, the asked method's best one, every distance, and whether they contradict."""

    asked: str
    best: str
    asked_best: str
    distances: dict[str, float] = field(default_factory=dict)
    contradicts: bool = False
    matches: bool = False
    #: The nearest candidate itself, and the scene's specular model its name is relative to.
    best_candidate: Candidate | None = None
    own: str = DEFAULT_SPECULAR_MODEL

    @property
    def sentence(self) -> str:
        d = self.distances
        if not self.matches:
            return f"matches none of the methods (nearest: {self.best}, rmse {d[self.best]:.2g})"
        if not self.contradicts:
            return f"matches {self.best} (rmse {d[self.best]:.2g})"
        return (f"asked for {self.asked}; matches {self.best} (rmse {d[self.best]:.2g}) far better than "
                f"{self.asked_best} ({d[self.asked_best]:.2g}): {_meaning(self.asked, self.best_candidate, self.own)}")

    def to_json(self) -> dict:
        return {"asked": self.asked, "nearest": self.best, "matches": self.matches, "asked_best": self.asked_best,
                "contradicts": self.contradicts, "distances": self.distances}


def _meaning(asked: str, best: Candidate, own: str) -> str:
    other_model = best.model != own
    if other_model and best.shading == asked:
        return f"its specular term is {specular_model(best.model).lobe}, not the scene's {specular_model(own).label}"
    what = SHADING_METHODS[best.shading].does
    if (best.shading, best.variant) == ("flat", "per pixel"):
        what = "lights every pixel with the face normal"
    return (f"this renderer {what} in its {SHADING_METHODS[asked].label} mode"
            + (f", with {specular_model(best.model).lobe} specular" if other_model else ""))


def identify(image: np.ndarray, scene: m.Scene, shading: str, mask: np.ndarray, *, transform=None,
             floor: float = 0.0, renders: dict[Candidate, np.ndarray] | None = None) -> Identification:
    """Name the candidate nearest to ``image`` over ``mask`` (module docstring).

    ``transform`` maps our renders to the image's display (clip, quantise); ``floor`` is the display's rounding
    (RMS over ``mask``): what a match may differ by, and a gain below which nothing contradicts; ``renders``
    caches our scene-referred candidate images of this scene: read, and filled with those rendered here.
    """
    if shading not in SHADINGS:
        raise ValueError(f"shading: must be one of {SHADINGS}, got {shading!r}")
    own = scene_model(scene)
    image = np.asarray(image, dtype=np.float64)
    distances: dict[str, float] = {}
    asked_names = []
    by_name: dict[str, Candidate] = {}
    renders = {} if renders is None else renders
    for candidate in candidates(scene):
        if candidate not in renders:
            renders[candidate] = render_candidate(scene, candidate)
        rgb = renders[candidate]
        if transform is not None:
            rgb = transform(rgb)
        name = candidate.name(own)
        by_name[name] = candidate
        distances[name] = trimmed_rms(image, rgb, mask)
        if candidate.shading == shading and candidate.model == own:
            asked_names.append(name)
    preference = asked_names + [name for name in distances if name not in asked_names]  # ties: the first
    best = min(preference, key=distances.get)
    asked_best = min(asked_names, key=distances.get)
    contradicts = (best not in asked_names and distances[best] <= floor
                   and distances[best] <= CLEARLY_BETTER * distances[asked_best]
                   and distances[asked_best] - distances[best] > floor)
    if not contradicts and distances[asked_best] - distances[best] <= floor:
        best = asked_best  # candidates that render alike here: the asked one is as good a name
    return Identification(shading, best, asked_best, distances, contradicts, matches=distances[best] <= floor,
                          best_candidate=by_name[best], own=own)
