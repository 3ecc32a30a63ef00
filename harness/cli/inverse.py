"""``harness inverse photometric`` and ``harness inverse fit``: normals and material from images.

Which light lit which image (photometric): ``--scene`` once per image (each scene has exactly one light),
or ``--scene`` once with exactly as many lights as images (image k lit by light k alone), or ``--scene``
once with ``--to-light X,Y,Z`` once per image (directional lights of ``--irradiance``; the scene's lights
are ignored). Point and spot lights need each pixel's surface position: EXR images written by
``harness render`` carry it (``position.X/Y/Z``), as well as ``object_id`` (the mask) and ``normal`` (the
ground truth the normal error is measured against).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from harness.cli.console import check_output_dir, float_option, int_option, print_json, table
from harness.errors import UserError
from harness.text import fmt
from harness.vocabulary import FIT_ITERATIONS, FIT_METHODS, FIT_PARAMETERS, PHOTOMETRIC_MAX_CONDITION


def _vector(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(f"{option}: expected numbers separated by commas, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise UserError(f"{option}: {text}: every number must be finite")
    return values


def _direction(text: str) -> list[float]:
    """One ``--to-light`` value: three finite numbers, not all zero (the direction is normalized later)."""
    values = _vector(text, "--to-light")
    if len(values) != 3:
        raise UserError(f"--to-light: expected X,Y,Z (three numbers), got {text!r}")
    if not any(values):
        raise UserError(f"--to-light: {text} is the zero vector, which points to no light")
    return values


def _read_images(paths: list[str]):
    import numpy as np

    from harness.imageio import read_image

    for path in paths:
        if not Path(path).is_file():
            raise UserError(f"{path}: no such image file")
    images, channels = [], []
    for path in paths:
        image, aovs = read_image(path)
        if images and image.shape != images[0].shape:
            raise UserError(f"{path}: image is {image.shape[1]}x{image.shape[0]}, {paths[0]} is "
                            f"{images[0].shape[1]}x{images[0].shape[0]}")
        images.append(image)
        channels.append(aovs)
    return np.stack(images), channels


def _load_scenes(paths: list[str], size: tuple[int, int]):
    from harness.scene.catalog import resolve_scene

    scenes = []
    for path in paths:
        scene = resolve_scene(path)
        if (scene.camera.height, scene.camera.width) != size:
            raise UserError(f"{path}: the camera renders {scene.camera.width}x{scene.camera.height}, the images "
                            f"are {size[1]}x{size[0]}")
        scenes.append(scene)
    return scenes


def _optional_aov(channels: dict, name: str):
    import numpy as np

    from harness.imageio import aov

    try:
        return aov(channels, name).astype(np.float64)
    except KeyError:
        return None


#: Unknowns per pixel of photometric stereo: the albedo-scaled normal, and with --ambient estimate the
#: ambient term too; each needs one image.
_UNKNOWNS = {"given": 3, "estimate": 4}


def _ambient(text: str, size: tuple[int, int], count: int):
    import numpy as np

    if text == "estimate":
        if count < _UNKNOWNS["estimate"]:
            raise UserError(f"--ambient estimate: needs at least {_UNKNOWNS['estimate']} images (the ambient "
                            f"term is a fourth unknown beside the normal's three), got {count}")
        return "estimate"
    try:
        value = float(text)
    except ValueError:
        pass
    else:
        if not (np.isfinite(value) and value >= 0):
            raise UserError(f"--ambient: must be a finite number >= 0 (light added to every pixel), got {text}")
        return value
    if not Path(text).is_file():
        raise UserError(f"--ambient: expected a number, 'estimate' or an image file, got {text!r}")
    from harness.imageio import read_image

    image, _ = read_image(text)
    if image.shape[:2] != size:
        raise UserError(f"--ambient: {text} is {image.shape[1]}x{image.shape[0]}, the images are {size[1]}x{size[0]}")
    return image


def cmd_photometric(args) -> int:
    from harness.inverse.lights import light_field, lights_for_images, needs_positions
    from harness.inverse.output import write_photometric
    from harness.inverse.photometric import photometric_stereo

    check_output_dir(args.out)
    to_light = [_direction(t) for t in args.to_light] if args.to_light else None
    if args.irradiance is not None and to_light is None:
        raise UserError("--irradiance: only with --to-light (the scene's lights have their own intensities)")
    images, channels = _read_images(args.images)
    count, size = len(images), images.shape[1:3]
    if count < _UNKNOWNS["given"]:
        raise UserError(f"images: photometric stereo needs at least {_UNKNOWNS['given']} images, got {count}")
    if to_light is not None and len(to_light) != count:
        raise UserError(f"--to-light: given {len(to_light)} times for {count} images; give one direction per image")
    ambient = _ambient(args.ambient, size, count)
    scenes = _load_scenes(args.scene, size)
    try:
        lights = lights_for_images(scenes, count, to_light=to_light,
                                   irradiance=1.0 if args.irradiance is None else args.irradiance)
    except ValueError as error:
        raise UserError(f"--scene/--to-light: {error}") from None
    positions = _optional_aov(channels[0], "position") if needs_positions(lights) else None
    if needs_positions(lights) and positions is None:
        raise UserError(f"{args.images[0]}: point and spot lights need each pixel's surface position; give EXR "
                        "images with position.X/Y/Z channels (harness render writes them) or use --to-light")
    object_id = _optional_aov(channels[0], "object_id")
    truth = _optional_aov(channels[0], "normal")
    directions, irradiance = light_field(lights, size, positions)
    try:
        result = photometric_stereo(images, directions, irradiance, ambient=ambient,
                                    mask=None if object_id is None else object_id > 0,
                                    noise_sigma=args.noise_sigma, shadow_threshold=args.shadow_threshold,
                                    max_condition=args.max_condition, max_rejections=0 if args.no_reject else None)
    except ValueError as error:
        raise UserError(str(error)) from None
    metadata = {"images": args.images, "scenes": args.scene, "lights": [type(light).__name__ for light in lights],
                "to_light": to_light, "ambient": args.ambient, "noise_sigma": args.noise_sigma,
                "shadow_threshold": args.shadow_threshold, "max_condition": args.max_condition,
                "reject_outliers": not args.no_reject, "truth": "normal AOV of the first image" if truth is not None
                else None}
    summary = write_photometric(args.out, result, truth_normals=truth, metadata=metadata)
    if args.json:
        print_json({"out": args.out, **summary})
        return 0
    table(f"photometric stereo: {count} images", ["status", "pixels"], [[k, v] for k, v in summary["status"].items()])
    if truth is not None:
        rows = [[name, *(f"{stats[k]:.4g}" if stats["count"] else "–" for k in ("mean", "median", "p95", "max")),
                 stats["count"]] for name, stats in summary["normal_error_deg"].items()]
        table("normal error against the images' normal AOV (degrees)", ["pixels", "mean", "median", "p95", "max",
                                                                       "count"], rows)
    print(f"wrote {', '.join(str(Path(args.out) / f) for f in summary['files'])}")
    return 0


def _assignments(items: list[str], option: str) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UserError(f"{option}: expected NAME=VALUE (e.g. kd=0.5 or kd=0.6,0.5,0.4), got {item!r}")
        values = _vector(value, option)
        out[name] = values[0] if len(values) == 1 else values
    return out


def cmd_fit(args) -> int:
    import numpy as np

    from harness.imageio import write_exr_image, write_png_preview
    from harness.inverse.fit import fit_by_rendering
    from harness.inverse.output import plot_convergence, write_map_png, write_normal_png
    from harness.jsonio import write_json
    from harness.mitsuba.variant import check_variant

    check_output_dir(args.out)
    if args.variant != "auto":
        check_variant(args.variant)
        if "_ad_" not in args.variant or not args.variant.endswith("_rgb"):
            raise UserError(f"--variant {args.variant}: fitting differentiates the render; use an AD RGB "
                            "variant such as llvm_ad_rgb")
    targets, _ = _read_images(args.targets)
    scenes = _load_scenes(args.scene, targets.shape[1:3])
    params = [p.strip() for p in args.params.split(",")]
    if not all(params):
        raise UserError(f"--params: an empty name in {args.params!r} (a leading, trailing or doubled comma)")
    try:
        fit = fit_by_rendering(targets, scenes, params=params, method=args.method, material=args.material,
                               init=_assignments(args.init, "--init") or None,
                               truth=_assignments(args.truth, "--truth") or None, iterations=args.iterations,
                               geometry=args.geometry, variant=args.variant,
                               progress=None if args.json or not sys.stderr.isatty()
                               else lambda i, loss: print(f"\r{i + 1}: loss {loss:.4g}", end="", file=sys.stderr))
    except ValueError as error:
        raise UserError(_flagged(str(error))) from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = ["fit.json", "convergence.png"]
    plot_convergence(out / "convergence.png", {fit.method: fit})
    for k, (image, target) in enumerate(zip(fit.images, targets, strict=True)):
        write_exr_image(out / f"fitted_{k}.exr", image, {"normal": fit.normal_map} if k == 0 else None)
        write_png_preview(out / f"fitted_{k}.png", image)
        write_map_png(out / f"residual_{k}.png", np.abs(image - target).mean(axis=-1), label="|fitted - target|")
        files += [f"fitted_{k}.exr", f"fitted_{k}.png", f"residual_{k}.png"]
    if "normals" in fit.values:
        np.save(out / "vertex_normals.npy", fit.values["normals"])
        write_normal_png(out / "normals.png", fit.normal_map)
        files += ["vertex_normals.npy", "normals.png"]
    summary = {**fit.summary(), "history": fit.history, "errors": fit.errors, "files": files}
    write_json(out / "fit.json", summary)
    if args.json:
        print_json({"out": args.out, **{k: v for k, v in summary.items() if k not in ("history", "errors")}})
        return 0
    if sys.stderr.isatty():
        print(file=sys.stderr)  # end the progress line
    rows = [[name, fmt(fit.initial.get(name)), fmt(value), fmt(fit.final_errors().get(name)),
             fmt(fit.sensitivity.get(name)) + (" (not determined)" if name in fit.undetermined() else "")]
            for name, value in fit.values.items() if name != "normals"]
    table(f"fit ({fit.method}, {fit.iterations} iterations, loss {fit.history['loss'][0]:.3g} -> "
          f"{fit.history['loss'][-1]:.3g})", ["parameter", "start", "fitted", "error vs --truth", "sensitivity"],
          rows)
    print(f"wrote {', '.join(str(out / f) for f in files)}")
    return 0


def _fraction(option: str):
    """An argparse ``type``: a number in [0, 1)."""
    number = float_option(option, 0.0)

    def parse(text: str) -> float:
        value = number(text)
        if value >= 1:
            raise UserError(f"{option}: must be < 1, got {value:g}")
        return value

    return parse


def _flagged(message: str) -> str:
    """The fit's message about its parameters (``init['kd']: …``, ``params: …``) as one about the options that
    set them (``--init kd: …``, ``--params: …``)."""
    import re

    message = re.sub(r"^(init|truth)\['(\w+)'\]", r"--\1 \2", message)
    return re.sub(r"^(init|truth|params|material|method|iterations|geometry):", r"--\1:", message)


def add_commands(subparsers, parser_class) -> None:
    """Add ``harness inverse photometric`` and ``harness inverse fit``."""
    inverse = subparsers.add_parser("inverse", help="recover normals and material from images").add_subparsers(
        dest="noun", required=True, parser_class=parser_class)
    ph = inverse.add_parser("photometric", help="photometric stereo: normals and albedo from K >= 3 images")
    ph.add_argument("images", nargs="+", help="images lit one light at a time (EXR with AOVs, PNG or .npy)")
    ph.add_argument("--scene", action="append", required=True,
                    help="the scene (once: its K lights, or with --to-light), or one per image with one light each")
    ph.add_argument("--to-light", action="append", metavar="X,Y,Z",
                    help="direction from the surface to image k's light (once per image; directional lights); "
                    "write --to-light=-0.5,0.3,1 when it starts with a minus sign")
    ph.add_argument("--irradiance", type=float_option("--irradiance", 0.0, lo_open=True), default=None,
                    help="intensity of the --to-light lights (default 1; the scene's lights have their own)")
    ph.add_argument("--ambient", default="0", help="ambient term ka·Ia: a number, an image file, or 'estimate'")
    ph.add_argument("--noise-sigma", type=float_option("--noise-sigma", 0.0), default=0.0,
                    help="image noise standard deviation, if known")
    ph.add_argument("--shadow-threshold", type=_fraction("--shadow-threshold"), default=0.02,
                    help="shadow level relative to the pixel's brightest sample, in [0, 1)")
    ph.add_argument("--max-condition", type=float_option("--max-condition", 1.0), default=PHOTOMETRIC_MAX_CONDITION,
                    help="flag pixels whose light directions have a larger condition number")
    ph.add_argument("--no-reject", action="store_true", help="plain least squares: no outlier rejection")
    ph.add_argument("--out", required=True, help="folder for normals.exr, the PNGs and photometric.json")
    ph.add_argument("--json", action="store_true")
    ph.set_defaults(func=cmd_photometric)

    f = inverse.add_parser("fit", help="fit material parameters (and vertex normals) by differentiable rendering")
    f.add_argument("targets", nargs="+", help="target images, one per scene")
    f.add_argument("--scene", action="append", required=True, help="scene of each target (start values from it)")
    f.add_argument("--params", default="kd,ks,n", help=f"comma-separated, out of {', '.join(FIT_PARAMETERS)}")
    f.add_argument("--method", choices=FIT_METHODS, default=None,
                   help="default: lm, or adam when fitting normals")
    f.add_argument("--iterations", type=int_option("--iterations", 1), default=None,
                   help=f"default: {', '.join(f'{k} {v}' for k, v in FIT_ITERATIONS.items())}")
    f.add_argument("--init", action="append", default=[], metavar="NAME=VALUE",
                   help="start value instead of the scene's, e.g. kd=0.3 or kd=0.6,0.5,0.4 (repeatable)")
    f.add_argument("--truth", action="append", default=[], metavar="NAME=VALUE",
                   help="true value, for the error history (repeatable)")
    f.add_argument("--material", default=None, help="the material to fit (default: the only one)")
    f.add_argument("--geometry", choices=("analytic", "mesh"), default="analytic",
                   help="mesh is needed to fit normals")
    f.add_argument("--variant", default="llvm_ad_rgb", help="an AD RGB variant")
    f.add_argument("--out", required=True, help="folder for fit.json, convergence.png and the fitted renders")
    f.add_argument("--json", action="store_true")
    f.set_defaults(func=cmd_fit)
