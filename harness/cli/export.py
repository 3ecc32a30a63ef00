"""``harness export SCENE --out DIR``: a scene's meshes, materials, lights and camera for another renderer."""

from __future__ import annotations

from pathlib import Path

from harness.cli.console import EXIT_OK, check_output_dir, parse_size, print_json
from harness.vocabulary import EXPORT_FORMATS, MESH_FORMATS


def cmd_export(args) -> int:
    from harness.export import MESH_DIR, export_scene
    from harness.scene.catalog import resolve_scene, with_size

    size = parse_size(args.size) if args.size else None
    check_output_dir(args.out)
    scene = with_size(resolve_scene(args.scene), size)
    formats = MESH_FORMATS if args.format == "all" else (args.format,)
    path = export_scene(scene, args.out, formats=formats)
    if args.json:
        print_json({"scene": str(path), "formats": list(formats), "width": scene.camera.width,
                    "height": scene.camera.height})
    else:
        print(f"wrote {path} and {len(scene.objects)} mesh(es) as {', '.join(formats)} in "
              f"{Path(args.out) / MESH_DIR}")
    return EXIT_OK


def add_commands(subparsers, parser_class) -> None:
    """Register ``harness export``."""
    e = subparsers.add_parser("export", help="write a scene's meshes, materials, lights and camera for "
                                             "another renderer")
    e.add_argument("scene", help="scene file or canonical scene name")
    e.add_argument("--format", choices=EXPORT_FORMATS, default="all",
                   help="mesh format (scene.json with materials, lights and camera is always written)")
    e.add_argument("--out", required=True, help="folder to write scene.json and meshes/ into")
    e.add_argument("--size", metavar="WxH", help="override the camera's resolution (e.g. 64x48)")
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=cmd_export)
