"""``harness refs build`` and ``harness refs verify``: reference sets."""

from __future__ import annotations

import sys
from pathlib import Path

from harness.cli.console import (
    EXIT_FAILED,
    EXIT_OK,
    add_size_options,
    check_output_dir,
    int_option,
    plural,
    print_json,
    scene_args,
    size_options,
    table,
)
from harness.cli.render import check_mode_options, mode_option, path_energy, warn_mono
from harness.vocabulary import ENERGY_POLICIES, MODES


def cmd_refs_build(args) -> int:
    from rich.progress import Progress

    from harness import refs
    from harness.executors import WorkerLostError
    from harness.mitsuba.variant import check_variant
    from harness.scene import load_scene

    energy_given = args.energy is not None
    energy = args.energy or "scale"
    size, scale = size_options(args)
    check_mode_options(args.mode, args.spp, energy_given)
    check_variant(args.variant)
    refs.check_executor(args.executor, args.scheduler, args.workers)
    check_output_dir(args.out)
    scenes = scene_args(args.scenes)
    geometries = ("analytic", "mesh") if args.geometry == "both" else (args.geometry,)
    items = refs.reference_items(scenes, geometries=geometries, mode=args.mode, spp=args.spp, size=size,
                                 scale=scale)
    refs.check_keys(items)
    for s in scenes:  # every scene valid before the first render
        scene = load_scene(s)
        warn_mono(scene, args.variant)
        if args.mode == "path":
            path_energy(scene, energy)
    with Progress(disable=args.json or not sys.stderr.isatty(), transient=True) as bar:
        task = bar.add_task("rendering references", total=len(items))

        def progress(event, item, record):
            bar.advance(task)
            if not args.json:
                what = "kept" if event == "skip" else f"rendered in {record['render_s']:.2f} s"
                bar.console.print(f"{item.key}: {what}")

        try:
            manifest = refs.build(items, args.out, variant=args.variant, workers=args.workers,
                                  executor=args.executor, scheduler=args.scheduler, progress=progress,
                                  attempts=args.attempts)
        except WorkerLostError as exc:
            print(f"harness refs build: {exc}", file=sys.stderr)
            return EXIT_FAILED
    if args.json:
        print_json({"out": args.out, "items": sorted(manifest["items"]),
                    "sizes": {item.key: [manifest["items"][item.key]["width"], manifest["items"][item.key]["height"]]
                              for item in items}})
    else:
        print(f"reference set {args.out}: {plural(len(manifest['items']), 'item')}, manifest "
              f"{Path(args.out) / refs.MANIFEST}")
    return EXIT_OK


def cmd_refs_verify(args) -> int:
    from harness import refs

    if args.set is None:  # the set the harness ships, wherever it is installed
        from harness.bundled import CANONICAL_REFERENCES
        from harness.scene.catalog import relative_to_cwd

        args.set = str(relative_to_cwd(CANONICAL_REFERENCES))
    manifest, problems = refs.verify(args.set, render=args.render)
    ok = not problems
    if args.json:
        print_json({"ok": ok, "items": len(manifest.get("items", {})),
                     "problems": [vars(p) for p in problems]})
    elif ok:
        also = ", and each renders the same today" if args.render else ""
        print(f"{args.set}: {plural(len(manifest['items']), 'item')}, every file present and unchanged{also}")
    else:
        table(f"{args.set}: {plural(len(problems), 'problem')}", ["file", "problem", "detail"],
               [[p.file, p.kind, p.detail] for p in problems])
    return EXIT_OK if ok else EXIT_FAILED


def add_commands(sub, Parser) -> None:
    refs = sub.add_parser("refs", help="reference sets").add_subparsers(dest="noun", required=True,
                                                                       parser_class=Parser)
    b = refs.add_parser("build", help="render (or resume) a reference set")
    b.add_argument("scenes", nargs="*", help="scene files or bundled scene names (default: the canonical scenes)")
    b.add_argument("--out", required=True)
    b.add_argument("--geometry", choices=("analytic", "mesh", "both"), default="both")
    b.add_argument("--mode", type=mode_option, choices=MODES, default=MODES[0])
    b.add_argument("--spp", type=int_option("--spp", 1), default=1, help="samples per pixel (path mode)")
    b.add_argument("--variant", default="auto")
    b.add_argument("--energy", choices=ENERGY_POLICIES,
                   help="path mode: scale materials with kd + ks > 1 down (default) or refuse them")
    b.add_argument("--workers", type=int_option("--workers", 1), default=1)
    b.add_argument("--executor", choices=("local", "dask"), default="local")
    b.add_argument("--scheduler", default=None, help="dask scheduler address (default: a LocalCluster)")
    add_size_options(b, "each scene's")
    b.add_argument("--attempts", type=int_option("--attempts", 1), default=3,
                   help="renders of an item whose worker dies before giving up")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_refs_build)
    v = refs.add_parser("verify", help="check a reference set against its manifest")
    v.add_argument("set", nargs="?", help="the set's folder (default: the canonical references the harness ships)")
    v.add_argument("--render", action="store_true",
                   help="also render each item again with the current code and compare the images (float32 "
                        "rounding tolerance; a difference is a problem 'differs')")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=cmd_refs_verify)
