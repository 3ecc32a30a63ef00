#!/usr/bin/env python3
"""A small, independent flat / Gouraud / Phong rasterizer in NumPy, reading only a ``harness export``.

It knows nothing of the harness: it reads ``scene.json`` (matrices, materials with their specular ``model``,
Phong or Blinn-Phong, lights) and the OBJ meshes it names, and writes an (H, W, 3) float32 ``.npy`` image of
linear radiance. It is the worked example of the
export conventions (``examples/README.md``) and what ``harness validate`` checks in the tests::

    harness validate --cmd "python examples/numpy_renderer.py {scene} {out} --shading {shading}" \\
        --output-format npy --scenes specular_sphere

``--break mirror`` (left-right mirrored image), ``--break flip`` (upside down) and ``--break exponent`` (the
specular exponent n/4) are deliberate bugs, for seeing how ``harness validate`` names them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

BREAKS = ("mirror", "flip", "exponent")
#: Shadow rays start this far (times 1 + the largest coordinate) off the surface, along its geometric normal,
#: so that they do not hit the triangle they start on.
RAY_OFFSET = 1e-5
#: ... and end this fraction of the way to a point light, so that a light on a surface does not shadow itself.
SHADOW_END = 1.0 - 1e-7


def load_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Corner positions and normals (F, 3, 3) of the triangles of an OBJ file with ``f v//vn`` faces."""
    positions, normals, corners = [], [], []
    for line in path.read_text().splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "v":
            positions.append([float(x) for x in fields[1:4]])
        elif fields[0] == "vn":
            normals.append([float(x) for x in fields[1:4]])
        elif fields[0] == "f":
            corners.append([[int(i) - 1 for i in token.split("//")] for token in fields[1:4]])
    corners = np.array(corners, dtype=np.int64).reshape(-1, 3, 2)
    return np.array(positions)[corners[..., 0]], np.array(normals)[corners[..., 1]]


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class Scene:
    """Everything of ``scene.json`` the renderer needs, with triangles of all objects concatenated."""

    def __init__(self, path: Path, exponent_scale: float = 1.0):
        data = json.loads(path.read_text())
        self.width, self.height = data["image"]["width"], data["image"]["height"]
        camera = data["camera"]
        self.view_projection = np.array(camera["projection"]) @ np.array(camera["view"])
        self.eye = np.array(camera["eye"])
        self.ambient = np.array(data["Ia"])
        self.lights = data["lights"]
        p, n, material_rows = [], [], []
        for obj in data["objects"]:
            corner_p, corner_n = load_obj(path.parent / obj["files"]["obj"])
            mat = data["materials"][obj["material"]]
            p.append(corner_p)
            n.append(corner_n)
            blinn = float(mat.get("model", "phong") == "blinn-phong")
            material_rows.append(np.tile([*mat["ka"], *mat["kd"], *mat["ks"], mat["n"] * exponent_scale, blinn],
                                         (len(corner_p), 1)))
        self.p, self.n = np.concatenate(p), np.concatenate(n)  # (F, 3, 3) corners
        self.material = np.concatenate(material_rows)  # (F, 11): ka, kd, ks, n, Blinn-Phong? of each triangle
        a, b, c = self.p[:, 0], self.p[:, 1], self.p[:, 2]
        ng = unit(np.cross(b - a, c - a))
        ng[np.einsum("ij,ij->i", ng, self.n.sum(axis=1)) < 0] *= -1.0  # agree with the vertex normals
        self.geometric_normal = ng
        self.scale = 1.0 + np.abs(self.p).max()

    def occluded(self, origin: np.ndarray, direction: np.ndarray, t_max: np.ndarray) -> np.ndarray:
        """Whether the rays origin + t·direction, 0 < t < t_max, hit any triangle (Möller–Trumbore)."""
        a = self.p[:, 0]
        e1, e2 = self.p[:, 1] - a, self.p[:, 2] - a
        hit = np.zeros(len(origin), bool)
        for start in range(0, len(origin), 256):
            o, d = origin[start:start + 256, None], direction[start:start + 256, None]
            pvec = np.cross(d, e2)
            det = np.einsum("rfk,fk->rf", pvec, e1)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                tvec = o - a
                u = (tvec * pvec).sum(-1) * inv
                qvec = np.cross(tvec, e1)
                v = (d * qvec).sum(-1) * inv
                t = (qvec * e2).sum(-1) * inv
                inside = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < t_max[start:start + 256, None])
            hit[start:start + 256] = (inside & (np.abs(det) > 0)).any(axis=1)
        return hit

    def shade(self, p: np.ndarray, n: np.ndarray, face: np.ndarray) -> np.ndarray:
        """The seed's model I = ka·Ia + Σ Ip·att·(kd·cosθ + ks·cosⁿα) at points p (N, 3) with normals n
        (cosⁿβ, β between N and H = unit(L + V), for materials whose ``model`` is ``"blinn-phong"``)."""
        mat = self.material[face]
        ka, kd, ks, shininess, blinn = mat[:, 0:3], mat[:, 3:6], mat[:, 6:9], mat[:, 9], mat[:, 10] > 0
        n = unit(n)
        view = unit(self.eye - p)
        out = ka * self.ambient
        ng = self.geometric_normal[face]
        for light in self.lights:
            ip = np.array(light["Ip"])
            if light["type"] == "directional":
                to_light = np.broadcast_to(-np.array(light["direction"]), p.shape)
                att, dist = np.ones(len(p)), np.full(len(p), np.inf)
            else:
                delta = np.array(light["position"]) - p
                dist = np.linalg.norm(delta, axis=1)
                to_light = delta / dist[:, None]
                c0, c1, c2 = light["attenuation"]
                att = 1.0 / (c0 + c1 * dist + c2 * dist * dist)
                if light["type"] == "spot":
                    cos_psi = -to_light @ np.array(light["direction"])
                    cone = np.where(cos_psi > 0, np.maximum(cos_psi, 0.0) ** light["exponent"], 0.0)
                    att = att * np.where(cos_psi >= math.cos(math.radians(light["cutoff_deg"])), cone, 0.0)
            cos_theta = np.einsum("ij,ij->i", n, to_light)
            lit = cos_theta > 0
            if light["shadows"] and lit.any():
                side = np.sign(np.einsum("ij,ij->i", ng, to_light))[:, None]
                origin = p + RAY_OFFSET * self.scale * side * ng
                lit[lit] &= ~self.occluded(origin[lit], to_light[lit], dist[lit] * SHADOW_END)
            mirror = 2.0 * cos_theta[:, None] * n - to_light
            cos_alpha = np.einsum("ij,ij->i", mirror, view)
            half = to_light + view
            length = np.linalg.norm(half, axis=1)
            cos_beta = np.einsum("ij,ij->i", n, half) / np.where(length > 0, length, 1.0)
            cos_alpha = np.where(blinn, np.where(length > 0, cos_beta, 0.0), cos_alpha)
            spec = np.where(cos_alpha > 0, np.maximum(cos_alpha, 0.0) ** shininess, 0.0)
            weight = (lit * att)[:, None] * ip
            out = out + weight * (kd * np.maximum(cos_theta, 0.0)[:, None] + ks * spec[:, None])
        return out


def clip_polygon(vertices: list[np.ndarray]) -> list[np.ndarray]:
    """Sutherland–Hodgman against OpenGL's near (z >= −w) and far (z <= w) planes.

    A vertex is (X, Y, Z, W, b0, b1, b2): clip position and barycentric weights in its original triangle.
    """
    for sign in (1.0, -1.0):  # near: z + w >= 0; far: w - z >= 0
        out = []
        for k, current in enumerate(vertices):
            previous = vertices[k - 1]
            d_cur, d_prev = current[3] + sign * current[2], previous[3] + sign * previous[2]
            if (d_cur >= 0) != (d_prev >= 0):
                out.append(previous + (current - previous) * (d_prev / (d_prev - d_cur)))
            if d_cur >= 0:
                out.append(current)
        vertices = out
        if not vertices:
            break
    return vertices


def rasterize(scene: Scene):
    """Per pixel: the nearest triangle (−1: none), its screen-linear and perspective-correct barycentrics."""
    h, w = scene.height, scene.width
    face_id = np.full((h, w), -1)
    bary_screen, bary_persp = np.zeros((h, w, 3)), np.zeros((h, w, 3))
    nearest = np.zeros((h, w))  # 1/W of the nearest surface so far (larger is nearer)
    clip = np.concatenate([scene.p, np.ones(scene.p.shape[:2] + (1,))], axis=2) @ scene.view_projection.T
    for f in range(len(clip)):
        polygon = clip_polygon([np.concatenate([clip[f, k], np.eye(3)[k]]) for k in range(3)])
        for k in range(1, len(polygon) - 1):
            tri = np.array([polygon[0], polygon[k], polygon[k + 1]])
            inv_w = 1.0 / tri[:, 3]
            # Pixel (i, j) has its centre at NDC x = 2(i + ½)/W − 1, y = 1 − 2(j + ½)/H: continuous pixel
            # coordinates are x = W/2·(1 + ndc_x), y = H/2·(1 − ndc_y), centres at (i + ½, j + ½).
            sx = 0.5 * w * (1.0 + tri[:, 0] * inv_w)
            sy = 0.5 * h * (1.0 - tri[:, 1] * inv_w)
            area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0])
            if not area != 0:
                continue
            i0, i1 = max(0, int(np.floor(sx.min() - 0.5))), min(w - 1, int(np.ceil(sx.max() - 0.5)))
            j0, j1 = max(0, int(np.floor(sy.min() - 0.5))), min(h - 1, int(np.ceil(sy.max() - 0.5)))
            if i0 > i1 or j0 > j1:
                continue
            px, py = np.meshgrid(np.arange(i0, i1 + 1) + 0.5, np.arange(j0, j1 + 1) + 0.5)
            lam = np.stack([(sx[(k + 1) % 3] - px) * (sy[(k + 2) % 3] - py)
                            - (sx[(k + 2) % 3] - px) * (sy[(k + 1) % 3] - py) for k in range(3)], -1) / area
            persp = lam * inv_w
            depth = persp.sum(-1)
            region = np.s_[j0:j1 + 1, i0:i1 + 1]
            win = (lam >= 0).all(-1) & (depth > nearest[region])
            nearest[region][win] = depth[win]
            face_id[region][win] = f
            bary_screen[region][win] = lam[win] @ tri[:, 4:]
            bary_persp[region][win] = (persp[win] / depth[win, None]) @ tri[:, 4:]
    return face_id, bary_screen, bary_persp


def render(scene: Scene, shading: str) -> np.ndarray:
    face_id, bary_screen, bary_persp = rasterize(scene)
    image = np.zeros((scene.height, scene.width, 3))
    covered = face_id >= 0
    faces = face_id[covered]
    if shading == "flat":
        every = np.arange(len(scene.p))
        colour = scene.shade(scene.p.mean(axis=1), scene.geometric_normal, every)
        image[covered] = colour[faces]
    elif shading == "gouraud":
        corners = np.repeat(np.arange(len(scene.p)), 3)
        colour = scene.shade(scene.p.reshape(-1, 3), scene.n.reshape(-1, 3), corners).reshape(-1, 3, 3)
        image[covered] = np.einsum("pk,pkc->pc", bary_screen[covered], colour[faces])
    else:
        normal = np.einsum("pk,pkc->pc", bary_screen[covered], scene.n[faces])
        position = np.einsum("pk,pkc->pc", bary_persp[covered], scene.p[faces])
        image[covered] = scene.shade(position, normal, faces)
    return image.astype(np.float32)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scene", type=Path, help="scene.json of a `harness export` folder")
    parser.add_argument("out", type=Path, help="output image (.npy)")
    parser.add_argument("--shading", choices=("flat", "gouraud", "phong"), default="phong")
    parser.add_argument("--break", dest="bug", choices=BREAKS, help="introduce a deliberate bug")
    args = parser.parse_args(argv)
    if args.out.suffix != ".npy":
        parser.error(f"{args.out}: this example writes .npy files only")
    image = render(Scene(args.scene, exponent_scale=0.25 if args.bug == "exponent" else 1.0), args.shading)
    if args.bug == "mirror":
        image = image[:, ::-1]
    elif args.bug == "flip":
        image = image[::-1]
    with open(args.out, "wb") as stream:  # np.save(path) would append ".npy" to other names
        np.save(stream, np.ascontiguousarray(image))
    return 0


if __name__ == "__main__":
    sys.exit(main())
