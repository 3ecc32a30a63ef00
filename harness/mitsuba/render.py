"""Render a scene model with Mitsuba 3 and our plugins into arrays (RGB + AOVs).

Ctrl-C (or SIGTERM, which the CLI turns into the same ``KeyboardInterrupt``) stops a render promptly and
raises ``KeyboardInterrupt``, whatever Mitsuba and Dr.Jit wrap it in: see :func:`interruptible` and
:func:`render_array`. Every call of ``mi.render`` in the harness goes through one of them.
"""

from __future__ import annotations

import contextlib
import hashlib
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from harness.interrupts import deferred, unwrapped
from harness.mitsuba.scene import scene_dict
from harness.mitsuba.variant import select_variant
from harness.plan import Plan, resolve_plan
from harness.scene import model as m
from harness.vocabulary import TERMS

#: Samples (pixels x samples per pixel) that one ``mi.render`` call of :func:`render_array` takes at most. A
#: call is one Dr.Jit kernel, which Ctrl-C cannot stop: Python handles the signal when the kernel returns.
#: Path mode costs about 0.35 us a sample here (2 shared cores), so a call of 2^20 samples ends within about
#: half a second; each call traces the integrator again (about 20 ms), a few per cent at that size.
SAMPLES_PER_CALL = 1 << 20


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """Inside the block Ctrl-C in Mitsuba raises ``KeyboardInterrupt`` itself, silently, once the block ends.

    While ``Integrator.render`` runs, Mitsuba replaces the SIGINT handler with its own, which logs the
    warning "Received interrupt signal, winding down.." on stdout and passes the signal on to Python's
    handler. Python would raise the ``KeyboardInterrupt`` in the Python code running next: usually our
    integrator as Dr.Jit traces it, inside ``mi.render``'s ``dr.custom`` operation, which re-raises it as the
    cause of a ``RuntimeError``. So inside the block Mitsuba logs errors only, the interrupt waits for the
    block's end (:func:`harness.interrupts.deferred`, under the CLI's handlers), and, under Python's own
    handler, an exception caused by an interrupt is raised as the interrupt
    (:func:`harness.interrupts.unwrapped`). (Warnings Mitsuba would log while rendering are lost with it;
    it logs its scene-loading warnings before.)

    Mitsuba's handler also cancels the integrator, which in scalar variants ends the render early with a
    partial image: the interrupt, raised as the block ends, keeps anyone from using it.
    """
    import mitsuba as mi

    level = mi.log_level()
    mi.set_log_level(mi.LogLevel.Error)
    try:
        with deferred(), unwrapped():
            yield
    finally:
        mi.set_log_level(level)


def _call_seed(seed: int, call: int) -> int:
    """The seed of call ``call`` of a render seeded ``seed``: ``seed`` itself for the first call, so that a
    render of one call is exactly ``mi.render``'s; a 32-bit hash of both after, so that the calls of one
    render, and those of renders with other seeds, draw independent samples."""
    if call == 0:
        return seed
    return int.from_bytes(hashlib.blake2b(f"{seed}/{call}".encode(), digest_size=4).digest(), "little")


def render_array(mi_scene, *, spp: int, seed: int = 0) -> np.ndarray:
    """``mi.render(mi_scene, spp=spp, seed=seed)`` as an evaluated ``(H, W, channels)`` float32 array, in
    calls of at most :data:`SAMPLES_PER_CALL` samples, so that Ctrl-C stops it within one call.

    The calls' images are averaged with their sample counts as weights. The film's ``box`` filter gives
    each sample the whole of its pixel, so that is the mean of all the samples of each pixel, as one call
    would compute it; the samples themselves differ from one call's, since each call is seeded anew
    (:func:`_call_seed`).
    """
    film = mi_scene.sensors()[0].film()
    width, height = film.crop_size()
    per_call = max(1, SAMPLES_PER_CALL // (int(width) * int(height)))
    import mitsuba as mi

    total, done, call = None, 0, 0
    while done < spp:
        count = min(per_call, spp - done)
        with interruptible():  # one block a call: an interrupt is raised between two calls
            # np.asarray evaluates the kernel, into float32 as rendered: a one-call render is returned as it is
            # (a float64 copy of a 4096² film and its 17 AOV channels was 2.5 GiB more).
            image = np.asarray(mi.render(mi_scene, spp=count, seed=_call_seed(seed, call)))
        if count == spp:
            return image
        # Several calls: their weighted sum in float64, so that averaging many calls loses nothing.
        if total is None:
            total = np.zeros(image.shape, dtype=np.float64)
        total += image * np.float64(count)
        del image
        done, call = done + count, call + 1
    total /= spp
    return total.astype(np.float32)


@dataclass
class MitsubaResult:
    """A rendered image: ``rgb`` (H,W,3) float32 linear, AOVs (H,W) or (H,W,3) float32, and how it was made.

    AOVs: ``ambient``, ``diffuse``, ``specular`` (the model's three terms, direct mode), ``position``
    (world), ``normal`` (world shading normal), ``depth`` (camera-space z, the distance along the view
    axis, as the rasterizer's z-buffer; 0 on a miss) and ``object_id`` (object index + 1; 0 on a miss).
    A mono variant's one channel is repeated into R, G, B (``rgb`` and the terms). ``plan`` is the
    :class:`harness.plan.Plan` the image was rendered with (its ``mono`` is the variant's).
    """

    rgb: np.ndarray
    aovs: dict[str, np.ndarray]
    variant: str
    render_s: float
    params: dict = field(default_factory=dict)
    plan: Plan | None = None


def _group(names: list[str], data: np.ndarray) -> dict[str, np.ndarray]:
    """Split channels named ``R, G, B, name.X, name.Y, name`` into arrays keyed by ``name``.

    A name's channels are adjacent, so each array is a view of ``data`` (float32 as rendered), not a copy: at
    4096² the film's 20 channels are 1.25 GiB.
    """
    out: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        out.setdefault(name.split(".")[0] if "." in name else name, []).append(i)
    grouped = {}
    for key, index in out.items():
        if index != list(range(index[0], index[0] + len(index))):
            raise ValueError(f"channels of {key!r} are not adjacent in {names}")
        view = data[..., index[0]] if len(index) == 1 else data[..., index[0]:index[-1] + 1]
        grouped[key] = view.astype(np.float32, copy=False)
    return grouped


def load(scene: m.Scene, *, geometry: str = "analytic", mode: str = "direct", spp: int = 1,
         variant: str = "auto", mono: bool = False, plan: str | Plan = "full"):
    """Select the variant and build the Mitsuba scene; returns (mi.Scene, variant)."""
    mi_scene, chosen, _ = _load(scene, geometry=geometry, mode=mode, spp=spp, variant=variant, mono=mono,
                                plan=plan)
    return mi_scene, chosen


def _load(scene: m.Scene, *, geometry: str, mode: str, spp: int, variant: str, mono: bool,
          plan: str | Plan) -> tuple:
    """(mi.Scene, variant, the plan as rendered)."""
    if mode == "path" and not (isinstance(plan, str) and plan == "full"):
        raise ValueError("plan: plans are derived for the local model (mode='direct'); path mode renders with "
                         "plan='full'")
    if mono and not (isinstance(plan, str) and plan == "full"):
        raise ValueError("mono: the plan chooses the colour flavour; pass mono=True only with plan='full'")
    resolved = resolve_plan(plan, scene, "mitsuba", geometry=geometry, samples_per_pixel=spp)
    chosen = select_variant(variant, mono=mono or resolved.mono)
    import mitsuba as mi

    if resolved.mono != mi.is_monochromatic:
        why = "requested" if mono or variant != "auto" else "no mono flavour is available"
        flavour = "mono" if mi.is_monochromatic else "rgb"
        resolved = replace(resolved, mono=mi.is_monochromatic,
                           reasons=resolved.reasons + (f"{flavour}: rendered in {chosen} ({why})",))
    from harness.plugins.loading import load_dict

    with interruptible():  # Ctrl-C in a plugin's constructor
        mi_scene = load_dict(scene_dict(scene, geometry=geometry, mode=mode, spp=spp, plan=resolved))
    return mi_scene, chosen, resolved


def render_scene(scene: m.Scene, *, geometry: str = "analytic", mode: str = "direct", spp: int = 1,
                 variant: str = "auto", mono: bool = False, seed: int = 0,
                 plan: str | Plan = "full") -> MitsubaResult:
    """Render ``scene`` with the ``phong_integrator``: deterministic pixel-centre samples in direct mode.

    ``geometry="analytic"`` renders the exact shapes (the ground truth), ``"mesh"`` the rasterizer's
    triangulation with the same vertex normals.

    ``plan`` (:mod:`harness.plan`): ``"full"`` (the default) models everything the scene describes, in
    rgb unless ``mono``; ``"minimal"`` only what can change a pixel (mono for grey scenes, no zero terms,
    no shadow rays that cannot hit). The default stays "full": the minimal image equals it only up to
    float32 rounding (mono's luminance weights), not bit for bit. Path mode takes only ``"full"``.
    """
    if spp < 1:
        raise ValueError(f"spp: must be >= 1, got {spp}")
    if mode == "direct" and spp != 1:
        raise ValueError("spp: the local Phong model is deterministic; use spp = 1 (one sample at the pixel "
                         "centre) or mode = 'path'")
    mi_scene, chosen, rendered_plan = _load(scene, geometry=geometry, mode=mode, spp=spp, variant=variant,
                                            mono=mono, plan=plan)
    start = time.perf_counter()
    data = render_array(mi_scene, spp=spp, seed=seed)
    render_s = time.perf_counter() - start
    bitmap = mi_scene.sensors()[0].film().bitmap()
    names = [bitmap.struct_()[i].name for i in range(bitmap.channel_count())]
    channels = _group(names, data)
    rgb = channels.pop("<root>", None)
    if rgb is None:
        if names[:3] == ["R", "G", "B"]:  # the film's first three channels: a view, not a copy
            rgb = data[..., :3]
            for c in names[:3]:
                channels.pop(c)
        else:
            rgb = np.stack([channels.pop(c) for c in ("R", "G", "B")], -1) if "R" in channels else channels.pop("Y")
    channels.pop("A", None)
    if rgb.ndim == 2:  # mono variant: one luminance channel, and one per term
        rgb = np.repeat(rgb[..., None], 3, axis=-1)
        for term in TERMS:
            if term in channels:
                channels[term] = np.repeat(channels[term][..., None], 3, axis=-1)
    unit = scene.length_unit()
    if "position" in channels and unit != 1:  # rendered in units of the scene's length unit (scene_dict)
        channels["position"] = channels["position"] * np.float32(unit)
    aovs = _finish_aovs(scene.camera, channels)
    if mode == "path" and spp > 1:
        # Averaged over a pixel's samples, ids and positions of edge pixels are blends that belong to no
        # surface: take the geometry AOVs from one deterministic sample at each pixel centre instead.
        centre = render_scene(scene, geometry=geometry, mode="direct", variant=chosen, mono=mono)
        aovs = {k: v for k, v in centre.aovs.items() if k not in TERMS}
    return MitsubaResult(rgb=rgb.astype(np.float32, copy=False), aovs=aovs, variant=chosen, render_s=render_s,
                         params={"geometry": geometry, "mode": mode, "spp": spp}, plan=rendered_plan)


def _finish_aovs(camera: m.Camera, channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    aovs = dict(channels)
    if "object_id" in aovs:
        aovs["object_id"] = np.rint(aovs["object_id"]).astype(np.float32)
        covered = aovs["object_id"] > 0
        if "position" in aovs:
            to_world = camera.to_world()
            depth = (aovs["position"].astype(np.float64) - to_world[:3, 3]) @ to_world[:3, 2]
            aovs["depth"] = np.where(covered, depth, 0.0).astype(np.float32)
    return aovs
