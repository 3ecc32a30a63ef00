"""``harness artefacts``: Mach bands, highlights and flat-shading errors of a scene."""

from __future__ import annotations

import sys
from pathlib import Path

from harness.cli.console import (
    EXIT_OK,
    add_size_options,
    announce_raster_compiling,
    check_output_dir,
    float_option,
    int_option,
    print_json,
    size_options,
    table,
    translated,
)
from harness.errors import UserError
from harness.text import fmt
from harness.vocabulary import SHADINGS


def cmd_artefacts(args) -> int:
    from harness.analysis.run import run_artefacts
    from harness.scene import load_scene
    from harness.scene.catalog import resized, scene_path

    size, scale = size_options(args)
    scene = scene_path(args.scene)
    check_output_dir(args.out)
    camera = resized(load_scene(scene), size=size, scale=scale).camera
    kwargs = {"size": (camera.width, camera.height)} if size or scale else {}
    for name in ("orientations", "tessellations", "exponents"):
        if getattr(args, name) is not None:
            kwargs[name] = getattr(args, name)
    announce_raster_compiling()
    try:
        with translated(exponents="--exponent", tessellations="--tessellation", orientations="--orientations"):
            result = run_artefacts(scene, args.out, shadings=args.shading or SHADINGS,
                                   progress=None if args.json else (lambda msg: print(msg, file=sys.stderr)),
                                   study=not args.no_study, **kwargs)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.json:
        print_json(result)
        return EXIT_OK
    mach = result.get("mach") or {}
    rows = []
    for shading, m in (mach.get("shadings") or {}).items():
        rows.append([shading, fmt(m.get("gradient_jump", {}).get("mean")), fmt(m.get("band", {}).get("mean")),
                     fmt(m.get("band", {}).get("max"))])
    if rows:
        table(f"Mach bands: {args.scene}", ["shading", "gradient jump (mean)", "band ΔL* (mean)", "band ΔL* (max)"],
               rows)
    print(f"wrote {Path(args.out) / 'artefacts.json'} and figures: {', '.join(result.get('files', []))}")
    return EXIT_OK


#: The most orientations a highlight sweep may average: 64 × the default 16's work (a standard error 8 times
#: smaller); a million ran without end.
MAX_ORIENTATIONS = 1024


def add_commands(sub, Parser) -> None:
    a = sub.add_parser("artefacts", help="Mach bands, highlights and flat-shading errors of a scene")
    a.add_argument("scene", help="scene file or bundled scene name")
    a.add_argument("--out", required=True, help="folder for artefacts.json and the figures")
    a.add_argument("--shading", action="append", choices=SHADINGS)
    a.add_argument("--orientations", type=int_option("--orientations", 1, MAX_ORIENTATIONS), default=None,
                   help=f"sphere rotations averaged in the highlight sweep (at most {MAX_ORIENTATIONS})")
    a.add_argument("--tessellation", dest="tessellations", type=int_option("--tessellation", 3, 4096),
                   action="append", help="tessellations of the highlight sweep (repeatable; default 4 to 64)")
    a.add_argument("--exponent", dest="exponents", type=float_option("--exponent", 0.0, lo_open=True),
                   action="append", help="specular exponents n of the highlight sweep (repeatable; default 10, "
                                         "30, 100, 300)")
    add_size_options(a)
    a.add_argument("--no-study", action="store_true", help="skip the scene-independent flat-assumption study")
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_artefacts)
