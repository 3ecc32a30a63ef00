"""``harness doctor`` and ``harness render``: the environment, and one image of a scene by either backend."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from harness.cli.console import (
    EXIT_OK,
    add_size_options,
    announce_raster_compiling,
    check_output_file,
    int_option,
    print_json,
    size_options,
    table,
)
from harness.errors import UserError
from harness.registry import integrator_mode
from harness.vocabulary import ENERGY_POLICIES, INTERPOLATIONS, MODES, SHADINGS


def cmd_doctor(args) -> int:
    import platform

    from harness.environment import versions
    from harness.mitsuba.variant import candidate_llvm_paths, configure_llvm, select_variant

    llvm = configure_llvm()  # before Mitsuba is imported: Dr.Jit reads DRJIT_LIBLLVM_PATH when it is
    variant = select_variant(args.variant)
    import mitsuba
    info = {
        "variant": variant,
        "llvm_path": llvm.path,
        "llvm_source": llvm.source,
        "llvm_usable": llvm.usable,
        "llvm_candidates": [p for p, _ in candidate_llvm_paths()],
        "versions": versions(),
        "variants": mitsuba.variants(),
        "cpu": platform.processor() or platform.machine(),
    }
    if args.json:
        print_json(info)
    else:
        rows = [["variant", variant], ["LLVM", f"{llvm.path} ({llvm.source}, usable={llvm.usable})"]]
        rows += [[k, v] for k, v in info["versions"].items()]
        table("harness doctor", ["what", "value"], rows)
    return EXIT_OK


#: ``render``'s options of each backend: dest -> (flag, default). Their argparse default is None, so that an
#: option of the other backend is refused instead of silently ignored; the defaults are filled in here.
MITSUBA_OPTIONS = {"geometry": ("--geometry", "analytic"), "mode": ("--mode", MODES[0]), "spp": ("--spp", 1),
                   "variant": ("--variant", "auto"), "energy": ("--energy", "scale")}


RASTER_OPTIONS = {"shading": ("--shading", "phong"), "interp": ("--interp", "screen"), "ssaa": ("--ssaa", 1),
                  "dtype": ("--dtype", "float32")}


def _backend_options(args) -> set[str]:
    """Refuse the other backend's options and fill in the defaults of this one's; returns the flags given."""
    own, other = (MITSUBA_OPTIONS, RASTER_OPTIONS) if args.backend == "mitsuba" else (RASTER_OPTIONS,
                                                                                       MITSUBA_OPTIONS)
    foreign = [flag for dest, (flag, _) in other.items() if getattr(args, dest) is not None]
    if foreign:
        backend = "raster" if args.backend == "mitsuba" else "mitsuba"
        raise UserError(f"{foreign[0]}: a {backend} option; it does not apply to --backend {args.backend}")
    given = {flag for dest, (flag, _) in own.items() if getattr(args, dest) is not None}
    for dest, (_, default) in own.items():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
    return given


def check_mode_options(mode: str, spp: int, energy_given: bool) -> None:
    """``--spp`` and ``--energy`` against ``--mode`` (render and refs build), before anything is rendered."""
    if mode == "direct" and spp != 1:
        raise UserError(f"--spp: --mode direct takes one deterministic sample at each pixel centre, got {spp}; "
                        "more samples need --mode path")
    if mode == "direct" and energy_given:
        raise UserError("--energy: applies to --mode path only (the local model takes any kd + ks)")


def mode_option(value: str) -> str:
    """``--mode``'s value; a former name (``phong``) still works, said deprecated in one line on stderr."""
    mode = integrator_mode(value)
    if mode != value:
        print(f"harness: --mode {value} is deprecated: it is called --mode {mode} now", file=sys.stderr)
    return mode


def path_energy(scene, policy: str):
    """``scene`` as path mode renders it (:func:`harness.scene.energy.energy_conserving`) and its scalings.

    ``policy="scale"`` says each scaling in one line on stderr; ``"error"`` refuses the first one.
    """
    from harness.scene.energy import energy_conserving

    scaled, scales = energy_conserving(scene)
    if scales and policy == "error":
        first = scales[0]
        raise UserError(f"{scene.file}: materials.{first.material}: kd + ks = {first.factor:g} > 1 in channel "
                        f"{first.channel}; path mode's normalized BSDF needs <= 1 (--energy scale divides kd "
                        f"and ks by {first.factor:g})")
    for scale in scales:
        print(f"harness: {scale.describe(str(scene.file))}", file=sys.stderr)
    return scaled, scales


def _first_colour(scene) -> tuple[str, tuple] | None:
    """The key and value of the first colour of ``scene`` that is not grey, or None."""
    colours = [("ambient.intensity", scene.ambient)]
    for name, mat in scene.materials.items():
        colours += [(f"materials.{name}.{k}", getattr(mat, k)) for k in ("ka", "kd", "ks")]
    colours += [(f"lights[{i}].intensity", light.intensity) for i, light in enumerate(scene.lights)]
    return next(((key, value) for key, value in colours if len(set(value)) > 1), None)


def warn_mono(scene, variant: str) -> None:
    """One line on stderr when a mono variant would render a scene with colours (they come out grey)."""
    if not variant.endswith("_mono"):
        return
    colour = _first_colour(scene)
    if colour:
        print(f"harness: warning: --variant {variant} renders one luminance channel, so {scene.file}'s colours "
              f"come out grey ({colour[0]} = {list(colour[1])}, and any other)", file=sys.stderr)


def _write_render(out: Path, rgb, aovs, metadata: dict) -> None:
    from harness.imageio import write_exr_image, write_png_preview

    out.parent.mkdir(parents=True, exist_ok=True)
    write_exr_image(out, rgb, aovs, metadata={k: json.dumps(v) if isinstance(v, dict) else str(v)
                                              for k, v in metadata.items()})
    try:
        write_png_preview(out.with_suffix(".png"), rgb)
    except BaseException:  # e.g. out of memory: no EXR without its preview (each write is atomic)
        out.unlink(missing_ok=True)
        raise


def cmd_render(args) -> int:
    from harness.scene.catalog import resized, resolve_scene

    given = _backend_options(args)
    size, scale = size_options(args)
    out = Path(args.out)
    if out.suffix.lower() != ".exr":
        raise UserError(f"--out: must end in .exr, got {args.out}")
    check_output_file(out)
    check_output_file(out.with_suffix(".png"), "--out (its PNG preview)")
    if args.backend == "mitsuba":
        from harness.mitsuba.variant import check_variant

        check_mode_options(args.mode, args.spp, "--energy" in given)
        check_variant(args.variant)
    scene = resized(resolve_scene(args.scene), size=size, scale=scale)  # validates before anything is written
    if args.backend == "mitsuba":
        from harness.mitsuba.render import render_scene

        warn_mono(scene, args.variant)
        rendered, scales = path_energy(scene, args.energy) if args.mode == "path" else (scene, [])
        result = render_scene(rendered, geometry=args.geometry, mode=args.mode, spp=args.spp,
                              variant=args.variant)
        meta = {"backend": "mitsuba", "variant": result.variant, "render_s": result.render_s, **result.params}
        if args.mode == "path":
            meta["energy"] = {s.material: s.factor for s in scales}
        rgb, aovs, seconds = result.rgb, result.aovs, result.render_s
    else:
        from harness.raster import render

        announce_raster_compiling()
        result = render(scene, shading=args.shading, interp=args.interp, ssaa=args.ssaa, dtype=args.dtype)
        seconds = result.timings["total"]  # the stages' sum (the other entries are its parts)
        meta = {"backend": "raster", "shading": args.shading, "interp": args.interp, "ssaa": args.ssaa,
                "dtype": args.dtype, "render_s": seconds}
        rgb, aovs = result.rgb, result.aovs
    meta["scene_hash"] = scene.content_hash()  # of the scene as rendered: at the resolution below
    meta.update(width=scene.camera.width, height=scene.camera.height)
    if scale is not None:
        meta["scale"] = scale
    _write_render(out, rgb, aovs, {**meta, "render_s": f"{seconds:.6f}"})
    if args.json:
        print_json({"out": args.out, "preview": str(out.with_suffix(".png")), **meta})
    else:
        print(f"wrote {args.out} and {out.with_suffix('.png')} ({seconds * 1e3:.1f} ms)")
    return EXIT_OK


#: ``--ssaa``: K × K samples per pixel, at most 16 × 16. The time grows with K² (a 512² image at K = 16 takes
#: 17 s and 0.5 GB on 2 cores); K = 1000 at 160 x 120 would be 1.9·10¹⁰ samples.
MAX_SSAA = 16


def add_commands(sub, Parser) -> None:
    d = sub.add_parser("doctor", help="print variant, LLVM path and versions")
    d.add_argument("--variant", default="auto")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=cmd_doctor)

    r = sub.add_parser("render", help="render a scene to EXR (+ PNG preview)")
    # The backends' options default to None (MITSUBA_OPTIONS, RASTER_OPTIONS hold the defaults): one given
    # for the other backend is refused.
    r.add_argument("scene", help="scene file or bundled scene name")
    r.add_argument("--backend", choices=("mitsuba", "raster"), default="mitsuba")
    r.add_argument("--out", required=True)
    r.add_argument("--geometry", choices=("analytic", "mesh"),
                   help="mitsuba: exact analytic shapes (truth, the default) or the rasterizer's triangulation")
    r.add_argument("--mode", type=mode_option, choices=MODES,
                   help="mitsuba: the local model, direct light only (default), or path tracing")
    r.add_argument("--spp", type=int_option("--spp", 1), help="mitsuba, path mode: samples per pixel (default 1)")
    r.add_argument("--variant", help="mitsuba: a Mitsuba RGB or mono variant (default auto)")
    r.add_argument("--energy", choices=ENERGY_POLICIES,
                   help="mitsuba, path mode: a material with kd + ks > 1 is scaled down to 1 (scale, the "
                        "default; said on stderr) or refused (error)")
    r.add_argument("--shading", choices=SHADINGS, help="raster (default phong)")
    r.add_argument("--interp", choices=INTERPOLATIONS,
                   help="raster: screen-space (the seed's scanline formulas, the default) or perspective-correct "
                        "interpolation")
    r.add_argument("--ssaa", type=int_option("--ssaa", 1, MAX_SSAA),
                   help="raster: K x K samples per pixel (default 1)")
    r.add_argument("--dtype", choices=("float32", "float64"), help="raster (default float32)")
    add_size_options(r)
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_render)
