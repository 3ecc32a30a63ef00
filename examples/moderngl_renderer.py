#!/usr/bin/env python3
"""A real OpenGL 4.5 flat / Gouraud / Phong renderer (moderngl, headless EGL), reading only a ``harness export``.

It knows nothing of the harness: it reads ``scene.json`` (matrices, materials, lights) and the JSON or PLY
meshes it names, draws every object with GLSL 4.50 core shaders into an offscreen framebuffer and writes an
(H, W, 3) float32 ``.npy`` image of linear radiance (or, with ``--png``, an 8-bit PNG), row 0 at the top. It
is what a third party's OpenGL renderer looks like behind ``harness validate``::

    pip install moderngl          # and an EGL driver: Debian's libegl1 libgl1-mesa-dri (Mesa llvmpipe) will do
    harness validate --cmd "python examples/moderngl_renderer.py {scene} {out} --shading {shading}" \\
        --output-format npy --scenes specular_sphere

The pipeline: an RGBA32F colour texture and a 24-bit depth buffer, depth test on, no culling, black
background, one sample per pixel (no MSAA); the image is read back with ``glReadPixels`` and its rows flipped
(OpenGL's row 0 is the bottom). The matrices of ``scene.json`` are used as they are (OpenGL conventions). The
model is the export's ``shading`` rules in float32 GLSL, with their numerically careful forms
(1 − cos α = |R − V|²/2, cosⁿ = exp(n·log1p(−(1 − cos))), the spot cone's 1 − cos ψ = |axis + L|²/2):

- ``--shading flat``: a geometry shader evaluates the model once per triangle, at its centroid with its
  geometric normal cross(b − a, c − a) (negated where it points against the sum of the vertex normals),
  V from the centroid, and emits it as a ``flat`` varying;
- ``--shading gouraud``: the vertex shader evaluates the model per vertex (vertex normal, V from the
  vertex); the colour is interpolated linearly in screen space;
- ``--shading phong``: the normal is interpolated linearly in screen space, the world position
  perspective-correctly (a ``smooth`` varying); the fragment shader renormalises the normal and evaluates the
  model per pixel.

Screen-linear varyings are, by default, emulated: q·w and w travel as perspective-correct varyings and the
fragment shader divides, which is exactly screen-linear inside a triangle and gives every vertex that
clipping creates its perspective-correct value (what the harness's rasterizer does). ``--noperspective
native`` uses GLSL's ``noperspective`` qualifier instead; on Mesa llvmpipe 22.3 that yields NaN pixels where a
triangle is clipped against two frustum planes (its clipper divides 0 by 0 there), e.g. the floor's corner
in ``directional_scene``.

Specular term per material ``model`` (a missing key is ``"phong"``): ``phong`` cosⁿα, R = 2(N·L)N − L,
cos α = R·V; ``blinn-phong`` cosⁿβ, cos β = N·H, H = unit(L + V). Point, spot and directional lights, up to
8, attenuation 1/(c0 + c1·d + c2·d²).

LIMITATION, LOUDLY: THERE ARE NO SHADOWS. Lights' ``shadows`` flags are ignored (like many real-time
renderers without shadow maps): in a scene with ``shadows = true`` every shadowed pixel comes out lit, and
``harness validate`` is right to fail it there.

Options that reproduce real renderers' deviations, for seeing what ``harness validate`` says about them:

- ``--8bit``: render into an RGBA8 (unsigned normalised) framebuffer instead of a float one: values clip to
  [0, 1] and are quantised to k/255 (linear, no sRGB), written as float32 k/255;
- ``--specular phong|blinn-phong``: use this specular model for every material, whatever the scene says
  (a renderer that only knows one);
- ``--break gouraud-per-pixel``: in Gouraud mode, light per pixel (exactly what Phong mode does): the
  "Gouraud that is really Phong" bug;
- ``--break no-attenuation``: ignore c1 and c2, att = 1/c0 (att = 1 where c0 = 0: no fall-off at all).

Conventions of real pipelines, each off by default, combinable (the model's are GLSL defines, so that the
default shaders are the same code):

- ``--png linear|srgb|gamma2.2``: write an 8-bit RGB PNG (``out`` ends in ``.png``; zlib, row filter 0) of
  codes round(255·f(clip(v, 0, 1))), f the identity, the sRGB OETF or v^(1/2.2); the fragment shader clips and
  encodes, so with ``--8bit`` the RGBA8 framebuffer holds the codes;
- ``--encode srgb|gamma2.2``: ``.npy`` output of f(clip(v, 0, 1)) instead of linear v, encoded likewise;
- ``--flat provoking-first|provoking-last``: flat mode as ``glShadeModel(GL_FLAT)``: the vertex shader lights
  each vertex (as Gouraud) into a ``flat`` varying, and the triangle takes the colour of its first or last
  exported vertex (``glProvokingVertex``);
- ``--separate-specular`` (``GL_SEPARATE_SPECULAR_COLOR``): wherever the model is evaluated, ambient + diffuse
  and the specular are each clamped to [0, 1], then added; ``--saturate-diffuse``: only ambient + diffuse is;
- ``--infinite-viewer`` (``GL_LIGHT_MODEL_LOCAL_VIEWER`` false): V is eye space's +z, i.e. minus the camera's
  forward direction (from ``view``), at every point, instead of unit(eye − p);
- ``--max-shininess N``: the specular exponent is min(n, N), the spot exponent min(e, N) (GL's limit: 128);
- ``--ungated-specular``: the specular term is added where N·L <= 0 too (diffuse stays gated; the specular
  factor is still 0 where cos α <= 0, or cos β <= 0).

Exit status: 0 written; 2 bad input (one line on stderr: a missing or malformed file, an unknown option or
value); 3 no OpenGL 4.5 context could be created through EGL (one line naming the cause).
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SHADINGS = ("flat", "gouraud", "phong")
SPECULAR_MODELS = ("phong", "blinn-phong")
BREAKS = ("gouraud-per-pixel", "no-attenuation")
MAX_LIGHTS = 8
LIGHT_TYPES = {"point": 0, "spot": 1, "directional": 2}


class BadInput(Exception):
    """Bad input: exit status 2, the message on one line."""


class NoContext(Exception):
    """No OpenGL context: exit status 3, the message on one line."""


# -- GLSL ----------------------------------------------------------------------------------------------------

_MODEL_GLSL = f"""
#define MAX_LIGHTS {MAX_LIGHTS}
uniform vec3 eye;
uniform vec3 view_direction;     // INFINITE_VIEWER: V for every point, eye space's +z in world space
uniform vec3 Ia;
uniform vec3 ka;
uniform vec3 kd;
uniform vec3 ks;
uniform float shininess;
uniform int blinn;               // 1: Blinn-Phong cos^n(beta), 0: Phong cos^n(alpha)
uniform int n_lights;
uniform int light_type[MAX_LIGHTS];          // 0 point, 1 spot, 2 directional
uniform vec3 light_position[MAX_LIGHTS];
uniform vec3 light_direction[MAX_LIGHTS];    // spot: unit cone axis; directional: unit L (towards the light)
uniform vec3 light_Ip[MAX_LIGHTS];
uniform vec3 light_attenuation[MAX_LIGHTS];  // c0, c1, c2
uniform float light_cone_edge[MAX_LIGHTS];   // 1 - cos(cutoff)
uniform float light_exponent[MAX_LIGHTS];

// log(1 + x) without the cancellation of log(1.0 + x) for small x (Goldberg's trick); `precise` keeps the
// compiler from folding (u - 1) back into x.
float log1p_(float x) {{
    precise float u = 1.0 + x;
    if (u == 1.0) return x;
    precise float d = u - 1.0;
    return log(u) * (x / d);
}}

// c^n from h = 1 - c (0 <= h): exp(n log1p(-h)) where c > 0, else 0; n = 0 gives 1 where c > 0.
float power_from_gap(float h, float n) {{
    if (!(h < 1.0)) return 0.0;
    if (n <= 0.0) return 1.0;
    return exp(n * log1p_(-h));
}}

// The colour sum. By default ambient + diffuse + specular is one sum (secondary is 0); SEPARATE_SPECULAR clamps
// the primary colour (ambient + diffuse) and the secondary (specular) to [0, 1] each, then adds them
// (GL_SEPARATE_SPECULAR_COLOR); SATURATE_DIFFUSE clamps only the primary.
vec3 combined(vec3 primary, vec3 secondary) {{
#if defined(SEPARATE_SPECULAR)
    return clamp(primary, 0.0, 1.0) + clamp(secondary, 0.0, 1.0);
#elif defined(SATURATE_DIFFUSE)
    return clamp(primary, 0.0, 1.0) + secondary;
#else
    return primary;
#endif
}}

vec3 shade(vec3 p, vec3 n_in) {{
    vec3 colour = ka * Ia;
    vec3 secondary = vec3(0.0);
    float n_len = length(n_in);
    if (!(n_len > 0.0)) return combined(colour, secondary);
    vec3 N = n_in / n_len;
#ifdef INFINITE_VIEWER
    vec3 V = normalize(view_direction);
#else
    vec3 V = normalize(eye - p);
#endif
    for (int k = 0; k < n_lights; ++k) {{
        vec3 L;
        float att = 1.0;
        if (light_type[k] == 2) {{
            L = light_direction[k];
        }} else {{
            vec3 delta = light_position[k] - p;
            float d = length(delta);
            if (!(d > 0.0)) continue;             // the point is at the light: no direction to it
            L = delta / d;
            vec3 c = light_attenuation[k];
            att = 1.0 / (c.x + c.y * d + c.z * d * d);
            if (light_type[k] == 1) {{
                vec3 a = light_direction[k] + L;  // 1 - cos(psi) = |axis + L|^2 / 2, psi: axis vs -L
                float h = 0.5 * dot(a, a);
                if (!(h <= light_cone_edge[k])) continue;
                if (light_exponent[k] > 0.0) att *= power_from_gap(h, light_exponent[k]);
            }}
        }}
        float cos_theta = dot(N, L);
#ifdef UNGATED_SPECULAR
        float diffuse_cos = max(cos_theta, 0.0);  // N.L <= 0: no diffuse, but the specular term all the same
#else
        if (!(cos_theta > 0.0)) continue;         // N.L <= 0: neither diffuse nor specular
        float diffuse_cos = cos_theta;
#endif
        vec3 gap;
        if (blinn == 1) {{
            vec3 H = L + V;
            float h_len = length(H);
            gap = h_len > 0.0 ? N - H / h_len : vec3(2.0, 0.0, 0.0);  // |N - H|^2 / 2 = 1 - cos(beta)
        }} else {{
            gap = 2.0 * cos_theta * N - L - V;                        // |R - V|^2 / 2 = 1 - cos(alpha)
        }}
        float spec = power_from_gap(0.5 * dot(gap, gap), shininess);
#if defined(SEPARATE_SPECULAR) || defined(SATURATE_DIFFUSE)
        colour += light_Ip[k] * att * kd * diffuse_cos;
        secondary += light_Ip[k] * att * ks * spec;
#else
        colour += light_Ip[k] * att * (kd * diffuse_cos + ks * spec);
#endif
    }}
    return combined(colour, secondary);
}}
"""

_HEADER = "#version 450 core\n"

#: Output encodings f of a clipped value c in [0, 1], written before the framebuffer (as a shader that
#: gamma-encodes does): the identity, the sRGB OETF (IEC 61966-2-1) and a pure power 1/2.2.
ENCODINGS = {
    "linear": "c",
    "srgb": "mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, greaterThan(c, vec3(0.0031308)))",
    "gamma2.2": "pow(c, vec3(1.0 / 2.2))",
}
#: --flat's provoking-vertex modes: the moderngl (glProvokingVertex) constant of each.
PROVOKING = {"provoking-first": "FIRST_VERTEX_CONVENTION", "provoking-last": "LAST_VERTEX_CONVENTION"}
#: How ambient + diffuse (primary) and specular (secondary) are summed: the GLSL define of each option.
COLOUR_SUMS = {"separate-specular": "SEPARATE_SPECULAR", "saturate-diffuse": "SATURATE_DIFFUSE"}


@dataclass(frozen=True)
class Conventions:
    """Real pipelines' conventions, each off (None, False) by default, when the export's rules hold."""

    flat: str | None = None         # a key of PROVOKING: flat mode lights per vertex, takes the provoking one's
    colour_sum: str | None = None   # a key of COLOUR_SUMS
    infinite_viewer: bool = False   # V = eye space's +z (GL_LIGHT_MODEL_LOCAL_VIEWER false)
    ungated_specular: bool = False  # the specular term where N.L <= 0 too
    encoding: str | None = None     # a key of ENCODINGS: clip to [0, 1] and encode in the fragment shader

    def header(self) -> str:
        """``#version`` and the defines that switch the model's conventions on."""
        defines = [COLOUR_SUMS[self.colour_sum]] if self.colour_sum else []
        defines += [name for name, on in (("INFINITE_VIEWER", self.infinite_viewer),
                                          ("UNGATED_SPECULAR", self.ungated_specular)) if on]
        return _HEADER + "".join(f"#define {name}\n" for name in defines)

    def fragment_output(self, value: str) -> str:
        """The fragment shader's output of the GLSL expression ``value``, encoded as :attr:`encoding` says."""
        if self.encoding is None:
            return f"out vec4 frag;\nvoid main() {{ frag = vec4({value}, 1.0); }}\n"
        return (f"vec3 encode(vec3 linear) {{ vec3 c = clamp(linear, 0.0, 1.0); return {ENCODINGS[self.encoding]}; }}\n"
                f"out vec4 frag;\nvoid main() {{ frag = vec4(encode({value}), 1.0); }}\n")


# Screen-space-linear varyings. GLSL's ``noperspective`` qualifier says exactly that, but Mesa's clipper
# (llvmpipe 22.3) computes its interpolation factor at a vertex it creates as 0/0 = NaN when a triangle is
# clipped against two frustum planes (draw_pipe_clip.c compares clip-space x but divides NDC x, equal on the
# first plane), so by default ("emulated") the shaders pass q·w and w as ordinary perspective-correct
# varyings and divide per fragment: (Σ λᵢ qᵢwᵢ/wᵢ / Σ λᵢ/wᵢ) / (Σ λᵢ wᵢ/wᵢ / Σ λᵢ/wᵢ) = Σ λᵢ qᵢ, screen-linear,
# with the perspective-correct value at every vertex clipping creates. "native" uses ``noperspective``.
_SCREEN_LINEAR = {
    "native": {"out": "noperspective out vec3 {name};", "in": "noperspective in vec3 {name};",
               "set": "{name} = {value};", "get": "{name}"},
    "emulated": {"out": "out vec3 {name}; out float {name}_w;", "in": "in vec3 {name}; in float {name}_w;",
                 "set": "{name} = ({value}) * gl_Position.w; {name}_w = gl_Position.w;",
                 "get": "({name} / {name}_w)"},
}


def _linear(mode: str, part: str, name: str, value: str = "") -> str:
    return _SCREEN_LINEAR[mode][part].format(name=name, value=value)


def phong_sources(mode: str, conventions: Conventions) -> dict:
    """Vertex and fragment shader of Phong shading: the normal screen-linear, the world position
    perspective-correct (a ``smooth`` varying), the model per fragment."""
    vertex = conventions.header() + f"""
uniform mat4 view_projection;
in vec3 in_position;
in vec3 in_normal;
out vec3 world;
{_linear(mode, "out", "normal")}
void main() {{
    gl_Position = view_projection * vec4(in_position, 1.0);
    world = in_position;
    {_linear(mode, "set", "normal", "in_normal")}
}}
"""
    fragment = conventions.header() + _MODEL_GLSL + f"""
in vec3 world;
{_linear(mode, "in", "normal")}
""" + conventions.fragment_output(f"shade(world, {_linear(mode, 'get', 'normal')})")
    return {"vertex_shader": vertex, "fragment_shader": fragment}


def gouraud_sources(mode: str, conventions: Conventions) -> dict:
    """Vertex and fragment shader of Gouraud shading: the model per vertex, the colour screen-linear."""
    vertex = conventions.header() + _MODEL_GLSL + f"""
uniform mat4 view_projection;
in vec3 in_position;
in vec3 in_normal;
{_linear(mode, "out", "colour")}
void main() {{
    gl_Position = view_projection * vec4(in_position, 1.0);
    {_linear(mode, "set", "colour", "shade(in_position, in_normal)")}
}}
"""
    fragment = conventions.header() + f"""
{_linear(mode, "in", "colour")}
""" + conventions.fragment_output(_linear(mode, "get", "colour"))
    return {"vertex_shader": vertex, "fragment_shader": fragment}


_FLAT_VS = """
uniform mat4 view_projection;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_world;
out vec3 v_normal;
void main() {
    v_world = in_position;
    v_normal = in_normal;
    gl_Position = view_projection * vec4(in_position, 1.0);
}
"""
_FLAT_GS = """
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
in vec3 v_world[];
in vec3 v_normal[];
flat out vec3 colour;
void main() {
    vec3 a = v_world[0], b = v_world[1], c = v_world[2];
    vec3 ng = cross(b - a, c - a);
    if (dot(ng, v_normal[0] + v_normal[1] + v_normal[2]) < 0.0) ng = -ng;
    vec3 value = shade((a + b + c) / 3.0, ng);   // shade() normalises; a zero normal gets ambient only
    for (int k = 0; k < 3; ++k) {
        colour = value;
        gl_Position = gl_in[k].gl_Position;
        EmitVertex();
    }
    EndPrimitive();
}
"""
# glShadeModel(GL_FLAT): each vertex lit as in Gouraud shading, the triangle takes its provoking vertex's colour.
_PROVOKING_VS = """
uniform mat4 view_projection;
in vec3 in_position;
in vec3 in_normal;
flat out vec3 colour;
void main() {
    gl_Position = view_projection * vec4(in_position, 1.0);
    colour = shade(in_position, in_normal);
}
"""


def flat_sources(conventions: Conventions) -> dict:
    """Flat shading's shaders: the model at the centroid in a geometry shader, or (``conventions.flat``) per
    vertex with a ``flat`` varying, whose value is the provoking vertex's."""
    fragment = conventions.header() + "flat in vec3 colour;\n" + conventions.fragment_output("colour")
    if conventions.flat:
        return {"vertex_shader": conventions.header() + _MODEL_GLSL + _PROVOKING_VS, "fragment_shader": fragment}
    return {"vertex_shader": conventions.header() + _FLAT_VS,
            "geometry_shader": conventions.header() + _MODEL_GLSL + _FLAT_GS, "fragment_shader": fragment}


# -- reading the export --------------------------------------------------------------------------------------

def _vector(value, length: int, what: str) -> list[float]:
    try:
        out = [float(x) for x in value]
    except (TypeError, ValueError):
        raise BadInput(f"{what}: expected {length} numbers, got {value!r}") from None
    if len(out) != length:
        raise BadInput(f"{what}: expected {length} numbers, got {value!r}")
    return out


def cone_edge(cutoff_deg: float) -> float:
    """1 − cos(cutoff) without cancellation: 2 sin²(cutoff/2) below 90°, 1 + sin(cutoff − 90°) from 90° on."""
    if cutoff_deg < 90.0:
        return 2.0 * math.sin(math.radians(cutoff_deg) / 2.0) ** 2
    return 1.0 + math.sin(math.radians(cutoff_deg - 90.0))


def load_json_mesh(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    data = json.loads(path.read_text())
    return (np.asarray(data["positions"], dtype=np.float64).reshape(-1, 3),
            np.asarray(data["normals"], dtype=np.float64).reshape(-1, 3),
            np.asarray(data["triangles"], dtype=np.int64).reshape(-1, 3))


def load_ply(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An ASCII PLY with ``x y z nx ny nz`` vertices (in that order) and triangle faces."""
    lines = path.read_text().splitlines()
    if not lines or lines[0].strip() != "ply" or "end_header" not in (line.strip() for line in lines):
        raise ValueError("not an ASCII PLY file")
    end = [line.strip() for line in lines].index("end_header")
    counts, names = {}, []
    for line in lines[1:end]:
        fields = line.split()
        if fields[:1] == ["format"] and fields[1:2] != ["ascii"]:
            raise ValueError("only ASCII PLY is read")
        if fields[:1] == ["element"]:
            counts[fields[1]] = int(fields[2])
        elif fields[:1] == ["property"] and len(counts) == 1:
            names.append(fields[-1])
    if names[:6] != ["x", "y", "z", "nx", "ny", "nz"]:
        raise ValueError(f"vertex properties must start x y z nx ny nz, got {names}")
    body = lines[end + 1:]
    nv, nf = counts.get("vertex", 0), counts.get("face", 0)
    vertices = np.array([line.split()[:6] for line in body[:nv]], dtype=np.float64).reshape(-1, 6)
    faces = np.array([line.split() for line in body[nv:nv + nf]], dtype=np.int64).reshape(-1, 4)
    if len(vertices) != nv or len(faces) != nf or (faces[:, 0] != 3).any():
        raise ValueError("truncated file or non-triangle faces")
    return vertices[:, :3], vertices[:, 3:], faces[:, 1:]


def load_mesh(folder: Path, files: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (V, 3), normals (V, 3), triangles (F, 3) of one object, from its JSON or else its PLY file."""
    for fmt, reader in (("json", load_json_mesh), ("ply", load_ply)):
        if fmt in files:
            path = folder / files[fmt]
            try:
                p, n, t = reader(path)
            except FileNotFoundError:
                raise BadInput(f"{path}: no such mesh file") from None
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise BadInput(f"{path}: unreadable mesh ({exc})") from None
            if len(t) and (t.min() < 0 or t.max() >= len(p)):
                raise BadInput(f"{path}: triangle indices out of range")
            return p, n, t
    raise BadInput(f"an object lists neither a JSON nor a PLY mesh (files: {sorted(files)})")


def load_scene(path: Path, specular: str | None, no_attenuation: bool, max_shininess: float | None = None) -> dict:
    """Everything the renderer draws, checked: size, matrix, eye, ambient, lights' uniforms, objects.

    ``max_shininess`` caps the specular and the spot exponents, as GL's 128 does."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise BadInput(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadInput(f"{path}: not a readable JSON file ({exc})") from None
    try:
        width, height = int(data["image"]["width"]), int(data["image"]["height"])
        camera = data["camera"]
        view = np.array(camera["view"], dtype=np.float64)
        view_projection = np.array(camera["projection"], dtype=np.float64) @ view
        eye = _vector(camera["eye"], 3, "camera.eye")
        ambient = _vector(data["Ia"], 3, "Ia")
        lights = data["lights"]
        materials = data["materials"]
        objects = data["objects"]
    except (KeyError, TypeError, ValueError) as exc:
        raise BadInput(f"{path}: not a harness export scene.json (missing or malformed {exc})") from None
    if width < 1 or height < 1 or view_projection.shape != (4, 4):
        raise BadInput(f"{path}: bad image size or camera matrices")
    # The infinite viewer's V, eye space's +z in world space (minus the camera's forward): view's rotation is
    # orthonormal, so its inverse is its transpose and the direction its third row (normalised in the shader).
    backward = view[2, :3]
    cap = math.inf if max_shininess is None else max_shininess
    if len(lights) > MAX_LIGHTS:
        raise BadInput(f"{path}: {len(lights)} lights; this renderer draws at most {MAX_LIGHTS}")
    uniforms = {"type": [], "position": [], "direction": [], "Ip": [], "attenuation": [], "cone_edge": [],
                "exponent": []}
    for k, light in enumerate(lights):
        kind = light.get("type")
        if kind not in LIGHT_TYPES:
            raise BadInput(f"lights[{k}].type: must be one of {', '.join(LIGHT_TYPES)}, got {kind!r}")
        try:
            uniforms["type"].append(LIGHT_TYPES[kind])
            uniforms["Ip"].append(_vector(light["Ip"], 3, f"lights[{k}].Ip"))
            if kind == "directional":
                uniforms["position"].append([0.0, 0.0, 0.0])
                uniforms["direction"].append([-x for x in _vector(light["direction"], 3, f"lights[{k}].direction")])
                uniforms["attenuation"].append([1.0, 0.0, 0.0])
            else:
                uniforms["position"].append(_vector(light["position"], 3, f"lights[{k}].position"))
                c0, c1, c2 = _vector(light["attenuation"], 3, f"lights[{k}].attenuation")
                if no_attenuation:
                    c0, c1, c2 = (c0 if c0 > 0 else 1.0), 0.0, 0.0
                uniforms["attenuation"].append([c0, c1, c2])
                uniforms["direction"].append(_vector(light["direction"], 3, f"lights[{k}].direction")
                                             if kind == "spot" else [0.0, 0.0, 0.0])
            spot = kind == "spot"
            uniforms["cone_edge"].append(cone_edge(float(light["cutoff_deg"])) if spot else 2.0)
            uniforms["exponent"].append(min(float(light["exponent"]), cap) if spot else 0.0)
        except KeyError as exc:
            raise BadInput(f"lights[{k}]: missing {exc}") from None
        except (TypeError, ValueError) as exc:
            raise BadInput(f"lights[{k}]: {exc}") from None
    draws = []
    for k, obj in enumerate(objects):
        try:
            material = materials[obj["material"]]
            record = {"ka": _vector(material["ka"], 3, "ka"), "kd": _vector(material["kd"], 3, "kd"),
                      "ks": _vector(material["ks"], 3, "ks"), "n": min(float(material["n"]), cap)}
            model = specular or material.get("model", "phong")
            files = obj["files"]
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInput(f"{path}: objects[{k}]: missing or malformed {exc}") from None
        if model not in SPECULAR_MODELS:
            raise BadInput(f"objects[{k}]: material model must be one of {', '.join(SPECULAR_MODELS)}, "
                           f"got {model!r}")
        record["blinn"] = int(model == "blinn-phong")
        draws.append((record, load_mesh(path.parent, files)))
    return {"width": width, "height": height, "view_projection": view_projection, "eye": eye,
            "view_direction": backward, "ambient": ambient, "lights": uniforms, "draws": draws}


# -- OpenGL --------------------------------------------------------------------------------------------------

def create_context():
    """A headless OpenGL 4.5 core context through EGL, or :class:`NoContext` naming why not."""
    try:
        import moderngl
    except ImportError as exc:
        raise NoContext(f"moderngl is not installed ({exc}); pip install moderngl") from None
    try:
        return moderngl.create_standalone_context(backend="egl", require=450)
    except Exception as exc:  # glcontext raises plain Exceptions carrying the EGL error
        cause = " ".join(str(exc).split()) or type(exc).__name__
        raise NoContext(f"no OpenGL 4.5 context through EGL (needs libEGL and a Mesa/GPU driver): {cause}") \
            from None


def _set(program, name: str, value) -> None:
    """Set a uniform the compiler kept (an unused one is optimised away)."""
    if name in program:
        program[name].value = value


def render(scene: dict, shading: str, *, eight_bit: bool = False, noperspective: str = "emulated",
           conventions: Conventions = Conventions()) -> np.ndarray:
    """Draw ``scene`` (from :func:`load_scene`) and return its (H, W, 3) float32 image, row 0 at the top."""
    ctx = create_context()
    try:
        if shading == "flat":
            sources = flat_sources(conventions)
            if conventions.flat:
                ctx.provoking_vertex = getattr(ctx, PROVOKING[conventions.flat])
        else:
            sources = (gouraud_sources if shading == "gouraud" else phong_sources)(noperspective, conventions)
        program = ctx.program(**sources)
        width, height = scene["width"], scene["height"]
        colour = ctx.texture((width, height), 4, dtype="f1" if eight_bit else "f4")
        depth = ctx.depth_texture((width, height))
        fbo = ctx.framebuffer(color_attachments=[colour], depth_attachment=depth)
        fbo.use()
        ctx.viewport = (0, 0, width, height)
        ctx.disable(ctx.CULL_FACE | ctx.BLEND)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)

        vp = scene["view_projection"]
        _set(program, "view_projection", tuple(vp.T.ravel()))  # column-major, as GL_FALSE wants
        _set(program, "eye", tuple(scene["eye"]))
        _set(program, "view_direction", tuple(scene["view_direction"]))
        _set(program, "Ia", tuple(scene["ambient"]))
        lights = scene["lights"]
        _set(program, "n_lights", len(lights["type"]))
        if lights["type"]:
            pad = MAX_LIGHTS - len(lights["type"])
            _set(program, "light_type", lights["type"] + [0] * pad)
            for name in ("position", "direction", "Ip", "attenuation"):
                _set(program, f"light_{name}", [tuple(v) for v in lights[name]] + [(0.0, 0.0, 0.0)] * pad)
            _set(program, "light_cone_edge", lights["cone_edge"] + [0.0] * pad)
            _set(program, "light_exponent", lights["exponent"] + [0.0] * pad)
        for material, (positions, normals, triangles) in scene["draws"]:
            if not len(triangles):
                continue
            for name in ("ka", "kd", "ks"):
                _set(program, name, tuple(material[name]))
            _set(program, "shininess", material["n"])
            _set(program, "blinn", material["blinn"])
            vertices = np.hstack([positions, normals]).astype("f4")
            vbo = ctx.buffer(vertices.tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(triangles, dtype="i4").tobytes())
            attributes = [name for name in ("in_position", "in_normal") if name in program]
            layout = " ".join("3f" if name in attributes else "12x" for name in ("in_position", "in_normal"))
            vao = ctx.vertex_array(program, [(vbo, layout, *attributes)], index_buffer=ibo, index_element_size=4)
            vao.render(mode=ctx.TRIANGLES)
            vao.release()
            vbo.release()
            ibo.release()
        ctx.finish()
        if eight_bit:
            raw = np.frombuffer(fbo.read(components=3, dtype="f1"), dtype=np.uint8)
            image = raw.reshape(height, width, 3).astype(np.float32) / np.float32(255.0)
        else:
            image = np.frombuffer(fbo.read(components=3, dtype="f4"), dtype=np.float32).reshape(height, width, 3)
        return np.ascontiguousarray(image[::-1])  # glReadPixels returns the bottom row first
    finally:
        ctx.release()


# -- writing PNG --------------------------------------------------------------------------------------------

def png_bytes(codes: np.ndarray) -> bytes:
    """An 8-bit RGB PNG of (H, W, 3) uint8 ``codes``, row 0 at the top: IHDR, one IDAT (filter 0), IEND."""
    height, width, _ = codes.shape

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    rows = np.hstack([np.zeros((height, 1), np.uint8), codes.reshape(height, 3 * width)])  # filter byte 0
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8 bits, truecolour, no interlace
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows.tobytes()))
            + chunk(b"IEND", b""))


# -- command line --------------------------------------------------------------------------------------------

def _exponent_cap(text: str) -> float:
    """--max-shininess's value: a number >= 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error on one line (and exit status 2), without the usage text."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(description=__doc__.split("\n")[0],
                     epilog="NO SHADOWS: lights' shadows flags are ignored; shadowed pixels come out lit.")
    parser.add_argument("scene", type=Path, help="scene.json of a `harness export` folder")
    parser.add_argument("out", type=Path, help="output image: .npy, float32 (H, W, 3), linear; .png with --png")
    parser.add_argument("--shading", choices=SHADINGS, default="phong",
                        help="flat (per triangle, geometry shader), gouraud (per vertex), phong (per pixel)")
    parser.add_argument("--8bit", dest="eight_bit", action="store_true",
                        help="render into an RGBA8 framebuffer: values clip to [0, 1] and quantise to k/255 "
                             "(linear), written as float k/255")
    parser.add_argument("--specular", choices=SPECULAR_MODELS,
                        help="use this specular model for every material instead of each material's 'model'")
    parser.add_argument("--noperspective", choices=tuple(_SCREEN_LINEAR), default="emulated",
                        help="how screen-linear varyings are made: emulated (q*w and w perspective-correct, "
                             "divided per fragment; the default) or native (GLSL noperspective: NaN on Mesa "
                             "llvmpipe 22.3 where a triangle is clipped against two frustum planes)")
    parser.add_argument("--break", dest="bug", choices=BREAKS,
                        help="a deliberate mistake: gouraud-per-pixel (Gouraud mode lights per pixel, i.e. "
                             "Phong), no-attenuation (att = 1/c0, ignoring c1 and c2; 1 where c0 = 0)")
    encoded = parser.add_mutually_exclusive_group()
    encoded.add_argument("--png", choices=tuple(ENCODINGS),
                         help="write an 8-bit RGB PNG (out *.png): codes round(255 f(clip(v, 0, 1))), f the "
                              "identity, the sRGB OETF or v^(1/2.2)")
    encoded.add_argument("--encode", choices=tuple(name for name in ENCODINGS if name != "linear"),
                         help=".npy output: write f(clip(v, 0, 1)) (sRGB OETF or v^(1/2.2)) instead of linear v")
    parser.add_argument("--flat", choices=tuple(PROVOKING),
                        help="flat mode as glShadeModel(GL_FLAT): light each vertex (as Gouraud), the triangle "
                             "takes its first or last vertex's colour (default: the model at the centroid)")
    colour_sum = parser.add_mutually_exclusive_group()
    colour_sum.add_argument("--separate-specular", dest="colour_sum", action="store_const",
                            const="separate-specular",
                            help="GL_SEPARATE_SPECULAR_COLOR: clamp ambient + diffuse and specular to [0, 1] "
                                 "each, then add them")
    colour_sum.add_argument("--saturate-diffuse", dest="colour_sum", action="store_const",
                            const="saturate-diffuse",
                            help="clamp ambient + diffuse to [0, 1], then add the unclamped specular")
    parser.add_argument("--infinite-viewer", action="store_true",
                        help="GL_LIGHT_MODEL_LOCAL_VIEWER false: V is eye space's +z (minus the camera's "
                             "forward) at every point, not unit(eye - p)")
    parser.add_argument("--max-shininess", type=_exponent_cap, metavar="N",
                        help="use min(n, N) as the specular exponent and min(e, N) as the spot exponent "
                             "(GL's limit is 128)")
    parser.add_argument("--ungated-specular", action="store_true",
                        help="add the specular term where N.L <= 0 too (the diffuse stays gated)")
    args = parser.parse_args(argv)
    prog = parser.prog
    conventions = Conventions(flat=args.flat, colour_sum=args.colour_sum, infinite_viewer=args.infinite_viewer,
                              ungated_specular=args.ungated_specular, encoding=args.png or args.encode)
    try:
        suffix = ".png" if args.png else ".npy"
        if args.out.suffix != suffix:
            raise BadInput(f"{args.out}: this example writes .npy files, or .png ones with --png")
        if not args.out.parent.is_dir():
            raise BadInput(f"{args.out.parent}: no such folder for the output")
        scene = load_scene(args.scene, args.specular, args.bug == "no-attenuation", args.max_shininess)
        shading = "phong" if (args.shading == "gouraud" and args.bug == "gouraud-per-pixel") else args.shading
        image = render(scene, shading, eight_bit=args.eight_bit, noperspective=args.noperspective,
                       conventions=conventions)
    except BadInput as exc:
        print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except NoContext as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 3
    with open(args.out, "wb") as stream:  # np.save(path) would append ".npy" to other names
        if args.png:  # the shader clipped and encoded: 255·value is within rounding of a code
            stream.write(png_bytes(np.rint(image.astype(np.float64) * 255.0).astype(np.uint8)))
        else:
            np.save(stream, image)
    return 0


if __name__ == "__main__":
    sys.exit(main())
