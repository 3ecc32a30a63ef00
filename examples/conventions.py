#!/usr/bin/env python3
"""What ``harness validate`` names for each real-pipeline convention of ``examples/moderngl_renderer.py``.

Every switch of the renderer runs through :func:`harness.validate.validate` on the canonical scenes at their own
size, against the committed reference set, beside the untouched renderer. A switch *changes* a case when its
image differs from the untouched one by more than the display's rounding (the trimmed RMS over the interior
that identification compares with, :mod:`harness.validate.methods`); in every such case the verdict must name
the switch's factor, and in no other case any factor. ``make conventions`` prints the README's table::

    python examples/conventions.py [--scenes S …] [--switches NAME …] [--out DIR] [--json FILE]

Exit status 0 when every case is named as it should be, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent
RENDERER = f"{{python}} {EXAMPLES / 'moderngl_renderer.py'} {{scene}} {{out}} --shading {{shading}}"


@dataclass(frozen=True)
class Switch:
    """A switch of the renderer, the factor (and value) validate must name where it changes the image, and the
    shading modes it acts in."""

    name: str
    options: str
    factor: str
    value: str
    output_format: str = "npy"
    shadings: tuple[str, ...] = ("flat", "gouraud", "phong")
    #: A switch that changes the output's encoding changes every case: it is named wherever anything is covered.
    always: bool = False


SWITCHES = (
    Switch("png-srgb", "--png srgb", "transfer", "format", "png", always=True),
    Switch("png-linear", "--png linear", "transfer", "linear", "png", always=True),
    Switch("png-gamma", "--png gamma2.2", "transfer", "gamma", "png", always=True),
    Switch("encode-srgb", "--encode srgb", "transfer", "srgb", always=True),
    Switch("encode-gamma", "--encode gamma2.2", "transfer", "gamma", always=True),
    Switch("provoking-first", "--flat provoking-first", "shading", "flat, provoking first", shadings=("flat",)),
    Switch("provoking-last", "--flat provoking-last", "shading", "flat, provoking last", shadings=("flat",)),
    Switch("separate-specular", "--separate-specular", "clamp", "terms"),
    Switch("saturate-diffuse", "--saturate-diffuse", "clamp", "diffuse"),
    Switch("infinite-viewer", "--infinite-viewer", "viewer", "infinite"),
    Switch("max-shininess", "--max-shininess 128", "exponent_limit", "limited"),
    Switch("ungated-specular", "--ungated-specular", "gating", "ungated"),
)
#: Values of one factor that a scene may render alike: ambient + diffuse saturated alone, or with the specular
#: term clamped too, differ only where the specular term alone exceeds 1.
SAME_WHERE_ALIKE = {("clamp", "terms"): {"terms", "diffuse"}, ("clamp", "diffuse"): {"terms", "diffuse"}}


@dataclass
class Row:
    """One case of one switch: whether the switch changed it, what validate named, and whether that is right."""

    switch: str
    scene: str
    shading: str
    changed: bool
    change: float
    floor: float
    conventions: dict
    passed: bool
    diagnosis: str
    right: bool

    def to_json(self) -> dict:
        return dict(self.__dict__)


def _image(case) -> np.ndarray:
    from harness.imageio import read_image

    return read_image(case.output)[0].astype(np.float64)


def change_of(switched: np.ndarray, untouched: np.ndarray, reference, display) -> tuple[float, float]:
    """(trimmed RMS of the switch's change over the interior off the clipped pixels, the display's rounding
    there): what identification can see, and what it cannot."""
    from harness.validate.diagnose import rms
    from harness.validate.judge import display_rounding
    from harness.validate.methods import trimmed_rms

    mask = reference.masks.get("interior", reference.masks["covered"]) & ~display.clipped(reference.rgb)
    floor = rms(display_rounding(display.apply(reference.rgb), display), mask) if mask.any() else 0.0
    return trimmed_rms(display.apply(switched), display.apply(untouched), mask), floor


def run(switches=SWITCHES, scenes=None, out: Path = Path("out/conventions"), refs_dir=None, cache_dir=None,
        progress=None) -> list[Row]:
    """Every switch on ``scenes`` (default: the canonical ones), judged against ``refs_dir`` (default: the
    committed reference set) or references cached in ``cache_dir``; the untouched renderer alongside."""
    from harness.scene.catalog import canonical_scene_paths
    from harness.validate import Display, validate

    scenes = [str(s) for s in (scenes or canonical_scene_paths())]
    if refs_dir is None and cache_dir is None:
        from harness.refs import canonical_reference_dir

        refs_dir = canonical_reference_dir()
    common = {"refs_dir": refs_dir, "cache_dir": cache_dir}
    plain = {(c.scene, c.shading): c for c in validate(RENDERER, scenes, out_dir=out / "untouched",
                                                       output_format="npy", **common)}
    rows = []
    for switch in switches:
        cases = validate(f"{RENDERER} {switch.options}", scenes, shadings=switch.shadings,
                         out_dir=out / switch.name, output_format=switch.output_format, **common)
        for case in cases:
            base = plain[(case.scene, case.shading)]
            conventions = case.verdict.method.conventions if case.verdict and case.verdict.method else {}
            reference = _reference(case)
            if switch.always:
                changed, change, floor = switch.value != "format", float("nan"), float("nan")
            else:
                display = case.verdict.transform or Display()
                change, floor = change_of(_image(case), _image(base), reference, display)
                changed = change > floor
            expected = SAME_WHERE_ALIKE.get((switch.factor, switch.value), {switch.value})
            right = (conventions.get(switch.factor) in expected and set(conventions) == {switch.factor}
                     if changed else not conventions)
            rows.append(Row(switch.name, case.scene, case.shading, changed, change, floor, conventions,
                            case.passed, case.diagnosis, right))
            if progress:
                progress(rows[-1])
    return rows


def _reference(case):
    from harness.imageio import read_image
    from harness.validate.references import Reference

    path = Path(case.references["mesh"])
    rgb, aovs = read_image(path)
    return Reference(rgb, aovs, path, "mesh")


def table(rows: list[Row]) -> str:
    """The README's lines: per switch, the cases it changes and what validate names there."""
    lines = ["| switch | cases it changes | named there | verdict where it changes nothing |", "|---|---|---|---|"]
    for switch in dict.fromkeys(r.switch for r in rows):
        mine = [r for r in rows if r.switch == switch]
        changed = [r for r in mine if r.changed]
        named = sorted({", ".join(f"{k} = {v}" for k, v in r.conventions.items()) or "nothing"
                        for r in changed})
        quiet = [r for r in mine if not r.changed]
        quiet_words = (f"{sum(r.passed for r in quiet)} of {len(quiet)} pass, nothing named"
                       if quiet and not any(r.conventions for r in quiet) else
                       ("–" if not quiet else "a factor named: wrong"))
        wrong = sum(not r.right for r in mine)
        lines.append(f"| `{switch}` | {len(changed)} of {len(mine)} | {'; '.join(named) or '–'}"
                     f"{f' ({wrong} wrong)' if wrong else ''} | {quiet_words} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="+", help="scene files or names (default: the canonical scenes)")
    parser.add_argument("--switches", nargs="+", choices=[s.name for s in SWITCHES], help="default: all")
    parser.add_argument("--out", type=Path, default=Path("out/conventions"))
    parser.add_argument("--cache", type=Path, help="reference cache, for scenes outside the reference set")
    parser.add_argument("--json", type=Path, help="write every row here")
    args = parser.parse_args(argv)
    switches = [s for s in SWITCHES if not args.switches or s.name in args.switches]
    rows = run(switches, args.scenes, args.out, cache_dir=args.cache,
               progress=lambda r: print(f"{r.switch:18s} {r.scene:18s} {r.shading:8s} changed={r.changed!s:5s} "
                                        f"named={r.conventions} {'ok' if r.right else 'WRONG'}", file=sys.stderr))
    if args.json:
        args.json.write_text(json.dumps([r.to_json() for r in rows], indent=1))
    print(table(rows))
    return 0 if all(r.right for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
