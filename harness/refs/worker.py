"""Rendering one item of a reference set: the worker that each executor runs (:mod:`harness.executors`).

:func:`render_item` writes the item's images and then its record; it is the function that process pools and
dask pickle by its module path, so it stays a plain module-level function.

Fault injection (tests only): with ``HARNESS_TEST_KILL_ONCE=KEY`` in its environment, the process rendering
item ``KEY`` kills itself with ``SIGKILL`` after writing the item's images and before its record, the
first time only (the file ``.items/KEY.killed`` records that it happened).
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from harness.environment import environment
from harness.jsonio import write_json
from harness.refs.manifest import FORMAT_VERSION, ITEMS_DIR, Item, sha256_file
from harness.registry import DEFAULT_INTEGRATOR_MODE

#: Environment variable of the fault-injection hook (see the module docstring).
KILL_ONCE_ENV = "HARNESS_TEST_KILL_ONCE"


def render_item(item: Item, out_dir: str, variant: str = "auto", *, base_dir: str | None = None,
                threads: int | None = None) -> dict:
    """Render one item into ``out_dir`` and return its record (also written to ``.items/KEY.json``).

    Parameters
    ----------
    item
        What to render.
    out_dir
        The reference set's folder.
    variant
        Mitsuba variant (``"auto"``: the best available).
    base_dir
        Folder that a relative ``item.scene`` is relative to (the driver's working directory, for workers
        that run elsewhere); ``None``: this process's working directory.
    threads
        Dr.Jit threads for this process (so that the workers of a local pool share the cores instead of each
        spreading over all of them); ``None``: Dr.Jit's default.
    """
    from harness.imageio import write_exr_image, write_png_preview
    from harness.mitsuba.render import render_scene
    from harness.plan import derive_plan
    from harness.scene.energy import energy_conserving

    out = Path(out_dir)
    scene = item.load(base_dir)
    if threads:
        import drjit as dr

        dr.set_thread_count(threads)
    scales = []
    if item.mode == "path":  # path mode's normalized BSDF needs kd + ks <= 1: scaled as the record says
        rendered, scales = energy_conserving(scene)
    else:
        rendered = scene
    result = render_scene(rendered, geometry=item.geometry, mode=item.mode, spp=item.spp, variant=variant)
    scene_hash = scene.content_hash()
    # What a minimal render of this scene would model, per backend (Mitsuba's only for the local model).
    minimal_plans = {"raster": derive_plan(scene, "raster").to_dict()}
    if item.mode == DEFAULT_INTEGRATOR_MODE:
        minimal_plans["mitsuba"] = derive_plan(scene, "mitsuba", geometry=item.geometry).to_dict()
    exr, png = out / f"{item.key}.exr", out / f"{item.key}.png"
    write_exr_image(exr, result.rgb, result.aovs,
                    metadata={"scene_hash": scene_hash, "variant": result.variant, "item": item.key})
    write_png_preview(png, result.rgb)
    (out / ITEMS_DIR).mkdir(exist_ok=True)
    _kill_once_hook(item.key, out)
    record = {
        "format": FORMAT_VERSION,
        "item": item.to_record(out, base_dir),
        "scene_name": scene.name,
        "scene_hash": scene_hash,
        "variant": result.variant,
        "render_s": round(result.render_s, 6),
        "rendered_at": time.time(),
        "width": scene.camera.width,
        "height": scene.camera.height,
        "files": {p.name: sha256_file(p) for p in (exr, png)},
        "environment": environment(),
        "plan": result.plan.to_dict(),
        "minimal_plans": minimal_plans,
        # Material -> the factor path mode divided its kd and ks by (harness.scene.energy); {} in direct mode.
        "energy": {scale.material: scale.factor for scale in scales},
    }
    write_json(out / ITEMS_DIR / f"{item.key}.json", record)
    return record


def _kill_once_hook(key: str, out: Path) -> None:
    """Test-only fault injection: see the module docstring."""
    if os.environ.get(KILL_ONCE_ENV) != key:
        return
    try:
        (out / ITEMS_DIR / f"{key}.killed").open("x").close()  # exclusive create: only the first time
    except FileExistsError:
        return
    os.kill(os.getpid(), signal.SIGKILL)
