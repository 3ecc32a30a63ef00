"""The OpenGL baseline's GLSL: the seed's model in float32 with the rasterizer's careful forms, and the vertex and
fragment shaders of each shading method (:mod:`harness.bench.opengl` draws with them), written for one scene's
lights: ``shade`` calls ``light_term`` once per light with its index and kind as constants, so that the compiler
keeps only the code of that kind (llvmpipe runs every side of a branch its SIMD lanes might take, and a loop over
uniform lights with ``continue`` as masked code: measured 2–3× the cost on a Phong frame and on the Gouraud
vertex stage, same images bit for bit)."""

from __future__ import annotations

from harness.registry import specular_model

#: The most lights the shaders take (uniform arrays).
MAX_LIGHTS = 8
#: The GLSL version: OpenGL 4.5 core.
GL_VERSION = 450
#: Light kinds (the ``light_type`` uniform).
POINT, SPOT, DIRECTIONAL = 0, 1, 2
#: The specular models the GLSL has a kernel for, by their registry code (the ``specular_model`` uniform).
PHONG, BLINN_PHONG = specular_model("phong").code, specular_model("blinn-phong").code
MODEL_CODES = {"phong": PHONG, "blinn-phong": BLINN_PHONG}

# -- GLSL ------------------------------------------------------------------------------------------------------

_HEADER = f"#version {GL_VERSION} core\n"

_MODEL = f"""
#define MAX_LIGHTS {MAX_LIGHTS}
uniform vec3 eye;
uniform vec3 Ia;
uniform vec3 ka;
uniform vec3 kd;
uniform vec3 ks;
uniform float shininess;
uniform int specular_model;                  // {BLINN_PHONG}: Blinn-Phong cos^n(beta), {PHONG}: Phong cos^n(alpha)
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

// One light's term; shade() calls it with constant k and kind (see the module's docstring), zero where the light
// does not reach p.
vec3 light_term(const int k, const int kind, vec3 p, vec3 N, vec3 V) {{
    vec3 L;
    float att = 1.0;
    if (kind == {DIRECTIONAL}) {{
        L = light_direction[k];
    }} else {{
        vec3 delta = light_position[k] - p;
        float d = length(delta);
        if (!(d > 0.0)) return vec3(0.0);     // the point is at the light: no direction to it
        L = delta / d;
        vec3 c = light_attenuation[k];
        att = 1.0 / (c.x + c.y * d + c.z * d * d);
        if (kind == {SPOT}) {{
            vec3 a = light_direction[k] + L;  // 1 - cos(psi) = |axis + L|^2 / 2, psi: axis vs -L
            float h = 0.5 * dot(a, a);
            if (!(h <= light_cone_edge[k])) return vec3(0.0);
            if (light_exponent[k] > 0.0) att *= power_from_gap(h, light_exponent[k]);
        }}
    }}
    float cos_theta = dot(N, L);
    if (!(cos_theta > 0.0)) return vec3(0.0);  // N.L <= 0: neither diffuse nor specular
    vec3 gap;
    if (specular_model == {BLINN_PHONG}) {{
        vec3 H = L + V;
        float h_len = length(H);
        gap = h_len > 0.0 ? N - H / h_len : vec3(2.0, 0.0, 0.0);  // |N - H|^2 / 2 = 1 - cos(beta)
    }} else {{
        gap = 2.0 * cos_theta * N - L - V;                        // |R - V|^2 / 2 = 1 - cos(alpha)
    }}
    float spec = power_from_gap(0.5 * dot(gap, gap), shininess);
    return light_Ip[k] * att * (kd * cos_theta + ks * spec);
}}
"""


def shading_function(light_kinds) -> str:
    """GLSL ``shade(p, n)``: ambient plus each light's term, the lights of ``light_kinds`` (:data:`POINT`,
    :data:`SPOT`, :data:`DIRECTIONAL`, in the scene's order) written out one call each (see ``light_term``)."""
    terms = "".join(f"    colour += light_term({k}, {kind}, p, N, V);\n" for k, kind in enumerate(light_kinds))
    return f"""
vec3 shade(vec3 p, vec3 n_in) {{
    vec3 colour = ka * Ia;
    float n_len = length(n_in);
    if (!(n_len > 0.0)) return colour;       // a zero normal: ambient only, as the rasterizer
    vec3 N = n_in / n_len;
    vec3 V = normalize(eye - p);
{terms}    return colour;
}}
"""


def varying(interp: str, name: str) -> dict[str, str]:
    """Declarations, assignment and read of a vec3 varying, screen-linear or perspective-correct.

    Screen-linear from perspective-correct varyings: q·w and w interpolate perspective-correctly, and
    (Σ λᵢ qᵢwᵢ/wᵢ / Σ λᵢ/wᵢ) / (Σ λᵢ wᵢ/wᵢ / Σ λᵢ/wᵢ) = Σ λᵢ qᵢ, the screen-space barycentric mean.
    """
    if interp == "perspective":
        return {"out": f"out vec3 {name};", "in": f"in vec3 {name};", "set": f"{name} = {{}};", "get": name}
    return {"out": f"out vec3 {name}; out float {name}_w;", "in": f"in vec3 {name}; in float {name}_w;",
            "set": f"{name} = ({{}}) * gl_Position.w; {name}_w = gl_Position.w;", "get": f"({name} / {name}_w)"}


def sources(shading: str, interp: str, light_kinds) -> dict[str, str]:
    """The vertex and fragment shaders of one shading method for a scene whose lights are of ``light_kinds``."""
    model = _MODEL + shading_function(light_kinds)
    if shading == "flat":
        vertex = _HEADER + model + """
uniform mat4 world_to_clip;
in vec3 in_position;
in vec3 in_centroid;
in vec3 in_face_normal;
flat out vec3 colour;
void main() {
    gl_Position = world_to_clip * vec4(in_position, 1.0);
    colour = shade(in_centroid, in_face_normal);
}
"""
        fragment = _HEADER + "flat in vec3 colour;\nout vec4 frag;\nvoid main() { frag = vec4(colour, 1.0); }\n"
    elif shading == "gouraud":
        colour = varying(interp, "colour")
        vertex = _HEADER + model + f"""
uniform mat4 world_to_clip;
in vec3 in_position;
in vec3 in_normal;
{colour["out"]}
void main() {{
    gl_Position = world_to_clip * vec4(in_position, 1.0);
    {colour["set"].format("shade(in_position, in_normal)")}
}}
"""
        fragment = _HEADER + f"""
{colour["in"]}
out vec4 frag;
void main() {{ frag = vec4({colour["get"]}, 1.0); }}
"""
    else:
        normal = varying(interp, "normal")
        vertex = _HEADER + f"""
uniform mat4 world_to_clip;
in vec3 in_position;
in vec3 in_normal;
out vec3 world;
{normal["out"]}
void main() {{
    gl_Position = world_to_clip * vec4(in_position, 1.0);
    world = in_position;
    {normal["set"].format("in_normal")}
}}
"""
        fragment = _HEADER + model + f"""
in vec3 world;
{normal["in"]}
out vec4 frag;
void main() {{ frag = vec4(shade(world, {normal["get"]}), 1.0); }}
"""
    return {"vertex_shader": vertex, "fragment_shader": fragment}
