"""``harness bench mitsuba``: our BSDF, emitter and integrator against Mitsuba's built-ins on one scene."""

from __future__ import annotations

from harness.bench.timing import time_renders


def _mitsuba_cases(size: int) -> dict[str, dict]:
    """One lit sphere on a floor, rendered four ways that compute the same local illumination."""
    import math

    import mitsuba as mi

    from harness.mitsuba.scene import sensor_dict
    from harness.scene import Camera

    camera = Camera(origin=(0.0, 2.0, 6.0), target=(0.0, 0.5, 0.0), up=(0.0, 1.0, 0.0), fov=40.0,
                    width=size, height=size)
    reflectance = 0.6

    def scene(integrator: dict, bsdf: dict, light: dict) -> dict:
        return {
            "type": "scene", "integrator": integrator, "sensor": sensor_dict(camera),
            "ball": {"type": "sphere", "center": [0, 1, 0], "radius": 1.0, "bsdf": bsdf},
            "floor": {"type": "rectangle", "bsdf": bsdf,
                      "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale([4, 4, 1])},
            "light": light,
        }

    diffuse = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [reflectance] * 3}}
    # The classic Phong BSDF with kd = R/π and ks = 0 is Mitsuba's diffuse BSDF exactly.
    phong = {"type": "phong", "kd": {"type": "rgb", "value": [reflectance / math.pi] * 3},
             "ks": {"type": "rgb", "value": [0.0] * 3}}
    builtin_point = {"type": "point", "position": [-2, 4, 3], "intensity": {"type": "rgb", "value": [30.0] * 3}}
    our_point = {"type": "point_light", "position": [-2, 4, 3], "intensity": {"type": "rgb", "value": [30.0] * 3},
                 "attenuation": [0.0, 0.0, 1.0]}
    # `direct` with emitter sampling only: BSDF samples can never hit a delta light, so they would only
    # add rays that contribute nothing; this is the same computation as the local model.
    direct = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
    ours = {"type": "phong_integrator", "aovs": False}
    return {
        "direct+diffuse": scene(direct, diffuse, builtin_point),
        "direct+phong": scene(direct, phong, builtin_point),
        "direct+phong+point_light": scene(direct, phong, our_point),
        "phong_integrator+phong+point_light": scene(ours, phong, our_point),
        # What a reference build pays: the same plus the 17 AOV channels (terms, geometry, object id).
        "phong_integrator+aovs": scene({"type": "phong_integrator", "aovs": True}, phong, our_point),
    }


def bench_mitsuba(*, size: int = 512, repeats: int = 5, variant: str = "auto") -> dict:
    """Our plugins against Mitsuba's built-ins on one scene, in one process.

    Ratios: ``bsdf`` = direct+phong / direct+diffuse (our BSDF vs the built-in ``diffuse``);
    ``emitter`` = direct+phong+point_light / direct+phong; ``integrator`` =
    phong_integrator / direct (both with our BSDF and light). ``goal_ratio``: the design goal, each within
    1.25×; it is reported beside each ratio, not checked (``harness bench`` exits 0 whatever the ratios, since
    timings on a shared machine vary from run to run).
    ``integrator_with_aovs`` is informative: the AOVs are extra output the built-in does not write.
    """
    import drjit as dr
    import mitsuba as mi

    from harness.mitsuba.render import interruptible
    from harness.mitsuba.variant import select_variant

    chosen = select_variant(variant)
    cases = {}
    for name, desc in _mitsuba_cases(size).items():
        with interruptible():
            scene = mi.load_dict(desc)

        def render(scene=scene):
            with interruptible():
                img = mi.render(scene, spp=1)
                dr.eval(img)
                dr.sync_thread()

        cases[name] = time_renders(render, repeats)
    t = {k: v["median_s"] for k, v in cases.items()}
    ratios = {
        "bsdf": t["direct+phong"] / t["direct+diffuse"],
        "emitter": t["direct+phong+point_light"] / t["direct+phong"],
        "integrator": t["phong_integrator+phong+point_light"] / t["direct+phong+point_light"],
        "integrator_with_aovs": t["phong_integrator+aovs"] / t["direct+phong+point_light"],
    }
    return {"variant": chosen, "size": size, "cases": cases, "ratios": ratios, "goal_ratio": 1.25}
