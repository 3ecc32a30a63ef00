"""``harness import MODEL --out scene.toml``: a scene that renders a model file at once."""

from __future__ import annotations

import sys
from pathlib import Path

from harness.cli.console import EXIT_OK, check_output_file, float_option, parse_size, print_json
from harness.errors import UserError
from harness.vocabulary import IMPORT_FOV, IMPORT_VIEW


def cmd_import(args) -> int:
    from harness.scene import loads
    from harness.scene.importer import DEFAULT_SIZE, import_scene

    model = Path(args.model)
    if not model.is_file():
        raise UserError(f"{args.model}: no such model file")
    out = check_output_file(args.out)
    if out.suffix.lower() != ".toml":
        raise UserError(f"--out: must end in .toml, got {args.out}")
    size = parse_size(args.size) if args.size else DEFAULT_SIZE
    text = import_scene(model, out, view=args.view, fov=args.fov, size=size, fill=args.fill,
                        progress=None if args.json else lambda message: print(message, file=sys.stderr))
    scene = loads(text, out)  # the scene must load as written before anything is written
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    summary = {"out": str(out), "model": str(model), "objects": [o.name for o in scene.objects],
               "materials": sorted(scene.materials), "lights": len(scene.lights),
               "size": [scene.camera.width, scene.camera.height]}
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {out}: {len(scene.objects)} object(s), materials {', '.join(summary['materials'])}, "
              f"{len(scene.lights)} light(s), {size[0]}x{size[1]}", file=sys.stdout)
    return EXIT_OK


def add_commands(sub, Parser) -> None:
    i = sub.add_parser("import", help="write a scene that renders a model file (OBJ/MTL, glTF, PLY, ...)")
    i.add_argument("model", help="mesh file; an OBJ's MTL materials are copied into the scene")
    i.add_argument("--out", required=True, help="scene file to write (.toml)")
    i.add_argument("--view", type=float_option("--view"), nargs=3, default=IMPORT_VIEW, metavar=("DX", "DY", "DZ"),
                   help=f"direction the camera looks along (default {' '.join(f'{v:g}' for v in IMPORT_VIEW)})")
    i.add_argument("--fov", type=float_option("--fov", 0.0, lo_open=True), default=IMPORT_FOV,
                   help=f"field of view along the width, degrees (default {IMPORT_FOV:g})")
    i.add_argument("--size", metavar="WxH", help="resolution (default 320x240)")
    i.add_argument("--fill", action="store_true", help="add a fill light below and right of the camera")
    i.add_argument("--json", action="store_true")
    i.set_defaults(func=cmd_import)
