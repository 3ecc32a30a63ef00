"""``harness plan [SCENE ...]``: each scene's minimal render plan per backend, and why."""

from __future__ import annotations

from harness.cli.console import EXIT_OK, print_json, table
from harness.vocabulary import BACKENDS, GEOMETRIES


def add_commands(subparsers, parser_class) -> None:
    """``harness plan [SCENE ...]``: each scene's minimal plan per backend, and why."""
    p = subparsers.add_parser("plan", help="what a minimal render of each scene models, per backend, and why")
    p.add_argument("scenes", nargs="*", help="scene files or bundled scene names (default: the canonical scenes)")
    p.add_argument("--backend", action="append", choices=BACKENDS, help="(repeatable; default: both)")
    p.add_argument("--geometry", choices=GEOMETRIES, default="analytic", help="Mitsuba's surfaces")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_plan)


def _cmd_plan(args) -> int:
    from harness.plan import derive_plan
    from harness.scene.catalog import canonical_scene_paths, resolve_scene

    scenes = [resolve_scene(p) for p in (args.scenes or canonical_scene_paths())]
    backends = args.backend or list(BACKENDS)
    plans = {s.name: {b: derive_plan(s, b, geometry=args.geometry if b == "mitsuba" else None)
                      for b in backends} for s in scenes}
    if args.json:
        print_json({name: {b: plan.to_dict() for b, plan in per.items()} for name, per in plans.items()})
        return EXIT_OK
    rows = []
    for name, per in plans.items():
        for backend, plan in per.items():
            rows.append([name, backend, "mono" if plan.mono else "rgb", ",".join(plan.light_types) or "-",
                         ",".join(map(str, plan.shadow_lights)) or "-", ",".join(plan.terms) or "-",
                         plan.samples_per_pixel, "; ".join(plan.reasons)])
    columns = ["scene", "backend", "colour", "lights", "shadows", "terms", "spp", "reasons"]
    table("harness plan", columns, rows)
    return EXIT_OK
