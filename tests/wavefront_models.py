"""OBJ/MTL models written by the tests: a UV sphere whose faces switch material mid-file, with or without ``vn``.

The sphere's upper half is "red", its lower half "blue", and the faces are written in bands that alternate
between the two halves' ``usemtl`` (red, blue, red, …), so the groups are not contiguous in the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.scene.geometry import uv_sphere

MTL = """# written by tests/wavefront_models.py
newmtl red
Ka 0.2 0.05 0.05
Kd 0.7 0.1 0.1
Ks 0.5 0.5 0.5
Ns 40
illum 2
map_Kd red_albedo.png
newmtl blue
Ka 0.05 0.05 0.2
Kd 0.1 0.2 0.7
Ks 0.3
Ns 8
illum 2
"""

#: A camera, ambient light and two lights around the sphere of :func:`write_sphere_obj`.
SCENE = """[camera]
origin = [0.5, 0.8, 4.0]
target = [0, 0, 0]
fov = 40
width = 64
height = 48

[ambient]
intensity = 0.2

[[lights]]
type = "point"
position = [3, 4, 5]
intensity = 0.8

[[lights]]
type = "directional"
direction = [1, 0.5, -1]
intensity = 0.3
"""


def write_sphere_obj(folder: Path, *, normals: bool, name: str = "sphere", segments: int = 16) -> Path:
    """A unit sphere as ``name.obj`` with ``name.mtl`` (red above the equator, blue below) in ``folder``."""
    p, faces = uv_sphere((0.0, 0.0, 0.0), 1.0, segments)
    upper = p[faces].mean(axis=1)[:, 1] > 0
    lines = [f"# {len(faces)} triangles", f"mtllib {name}.mtl", "o sphere"]
    lines += [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in p]
    if normals:
        lines += [f"vn {x:.17g} {y:.17g} {z:.17g}" for x, y, z in p]  # the exact sphere normal
    bands = np.array_split(np.arange(len(faces)), 6)
    for k, band in enumerate(bands):
        for half, material in ((upper, "red"), (~upper, "blue"))[:: 1 if k % 2 == 0 else -1]:
            chosen = band[half[band]]
            if len(chosen):
                lines.append(f"usemtl {material}")
                for face in faces[chosen] + 1:
                    lines.append("f " + " ".join(f"{i}//{i}" if normals else str(i) for i in face))
    (folder / f"{name}.mtl").write_text(MTL)
    path = folder / f"{name}.obj"
    path.write_text("\n".join(lines) + "\n")
    return path


def write_sphere_scene(folder: Path, *, normals: bool, extra: str = "") -> Path:
    """A scene rendering :func:`write_sphere_obj` with its own materials; ``extra`` goes into its object."""
    obj = write_sphere_obj(folder, normals=normals)
    path = folder / "scene.toml"
    path.write_text(SCENE + f'\n[[objects]]\nshape = "mesh"\nfile = "{obj.name}"\n{extra}')
    return path
