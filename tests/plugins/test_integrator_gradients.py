"""phong_integrator in an AD variant: d image / d ks exists at ks = 0, with and without the AOV path."""

from __future__ import annotations

import pytest
from environment_support import require_llvm


@pytest.mark.parametrize("aovs", [True, False])
def test_gradient_of_image_wrt_ks_is_nonzero_at_ks_zero(aovs):
    from harness.mitsuba.variant import select_variant

    require_llvm()  # the AD variants are JIT variants
    select_variant("llvm_ad_rgb")
    import drjit as dr
    import mitsuba as mi

    from harness.plugins.loading import load_dict

    scene = load_dict({
        "type": "scene", "integrator": {"type": "phong_integrator", "aovs": aovs},
        "sensor": {"type": "perspective", "fov": 30,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}},
                   "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}},
        "ball": {"type": "sphere", "bsdf": {"type": "phong", "kd": {"type": "rgb", "value": [0.5] * 3},
                                            "ks": {"type": "rgb", "value": [0.0] * 3}, "n": 20.0}},
        "sun": {"type": "directional_light", "direction": [0, 0, -1], "intensity": {"type": "rgb", "value": [1] * 3}},
    })
    params = mi.traverse(scene)
    dr.enable_grad(params["ball.bsdf.ks"])
    params.update()
    image = mi.render(scene, params, spp=1)
    dr.backward(dr.sum(image[..., :3]))
    # The highlight a small ks would add: a select on "BSDF value > 0" used to cut this to 0.
    assert dr.all(dr.grad(params["ball.bsdf.ks"]) > 1.0)
