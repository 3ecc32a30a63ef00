#!/usr/bin/env python3
"""What ``harness validate`` names for each real-pipeline convention of ``examples/moderngl_renderer.py``.

Every switch of the renderer draws every canonical scene at its own size in each shading mode it acts in, beside
the untouched renderer, and each image is judged as ``harness validate`` judges it (:func:`harness.validate.judge`
against the committed reference set, our rasterizer's image, the scene; in-process, so that the whole matrix
takes a minute or two). A switch *changes* a case when its image differs from the untouched one by more than the
display's rounding (the trimmed RMS over the interior that identification compares,
:mod:`harness.validate.methods`); in every such case the verdict must name the switch's factor, and in no other
case any factor. ``make conventions`` prints the README's table::

    python examples/conventions.py [--scenes S …] [--switches NAME …] [--out DIR] [--cache DIR] [--json FILE]

Exit status 0 when every case is named as it should be, 1 otherwise.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.validate import Display

EXAMPLES = Path(__file__).resolve().parent
SHADINGS = ("flat", "gouraud", "phong")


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
    """One case of one switch (``untouched``: the renderer as it is): whether the switch changed the image, what
    the verdict named, and whether that is right."""

    switch: str
    scene: str
    shading: str
    changed: bool
    change: float | None
    floor: float | None
    conventions: dict
    passed: bool
    diagnosis: str
    right: bool

    def to_json(self) -> dict:
        return dict(self.__dict__)


def _renderer():
    spec = importlib.util.spec_from_file_location("moderngl_renderer", EXAMPLES / "moderngl_renderer.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def change_of(switched: np.ndarray, untouched: np.ndarray, reference, display) -> tuple[float, float]:
    """(trimmed RMS of the switch's change over the interior off the clipped pixels, the display's rounding
    there): what identification can see, and what it cannot."""
    from harness.validate.judge import shading_region
    from harness.validate.methods import trimmed_rms

    mask, floor = shading_region(reference, display)
    return trimmed_rms(display.apply(switched), display.apply(untouched), mask), floor


def run(switches=SWITCHES, scenes=None, out: Path = Path("out/conventions"), refs_dir=None, cache_dir=None,
        progress=None) -> list[Row]:
    """Every switch on ``scenes`` (names, files or Scene objects; default: the canonical ones), judged against
    ``refs_dir`` (default: the committed reference set) or references cached in ``cache_dir``; the untouched
    renderer's rows first for each scene and mode. Images and exported scenes go to ``out``."""
    from harness.scene.catalog import canonical_scene_paths, resolve_scene

    gl = _renderer()
    if refs_dir is None and cache_dir is None:
        refs_dir = EXAMPLES.parent / "reference" / "canonical"
    rows = []
    for spec in scenes or canonical_scene_paths():
        bench = _Bench(gl, resolve_scene(spec), out, refs_dir, cache_dir)
        for shading in SHADINGS:
            untouched, _ = bench.draw(shading, "")
            rows.append(_row("untouched", bench.scene, shading, bench.judged(untouched, False, shading), False,
                             None, None, set()))
            for switch in (s for s in switches if shading in s.shadings):
                image, png = bench.draw(shading, switch.options, switch.output_format)
                verdict = bench.judged(image, png, shading)
                if switch.always:
                    changed, change, floor = switch.value != "format", None, None
                else:
                    change, floor = change_of(image, untouched, bench.refs["mesh"], verdict.transform or Display())
                    changed = change > floor
                expected = SAME_WHERE_ALIKE.get((switch.factor, switch.value), {switch.value})
                rows.append(_row(switch.name, bench.scene, shading, verdict, changed, change, floor, expected,
                                 switch.factor))
                if progress:
                    progress(rows[-1])
    return rows


class _Bench:
    """One scene: exported once, its references, our rasterizer's image per mode and our pipelines' images."""

    def __init__(self, gl, scene, out: Path, refs_dir, cache_dir):
        from harness.export import export_scene
        from harness.paths import safe_name
        from harness.validate import load_reference
        from harness.validate.methods import PipelineRenders

        self.gl, self.scene = gl, scene
        self.folder = out / safe_name(scene.name)
        self.scene_json = export_scene(scene, self.folder / "scene")
        self.refs = {g: load_reference(scene, g, refs_dir=refs_dir, cache_dir=cache_dir)
                     for g in ("mesh", "analytic")}
        self.renders = PipelineRenders(scene)  # shared by every switch and mode, as validate shares it by mode
        self._ours: dict[str, np.ndarray] = {}

    def draw(self, shading: str, options: str, output_format: str = "npy") -> tuple[np.ndarray, bool]:
        """The renderer's image through its command line (in-process), read as validate reads it."""
        from harness.imageio import read_image

        target = self.folder / f"{shading}{options.replace(' ', '')}.{output_format}"
        status = self.gl.main([str(self.scene_json), str(target), "--shading", shading, *options.split()])
        if status != 0:
            raise RuntimeError(f"moderngl_renderer.py {options} exited with {status}")
        return read_image(target)[0].astype(np.float64), output_format == "png"

    def judged(self, image: np.ndarray, png: bool, shading: str):
        from harness.raster import render
        from harness.validate import judge

        if shading not in self._ours:
            self._ours[shading] = render(self.scene, shading=shading).rgb.astype(np.float64)
        return judge(image, self.refs["mesh"], self._ours[shading], other=self.refs["analytic"], ldr=png,
                     scene=self.scene, shading=shading, candidate_renders=self.renders)


def _row(switch: str, scene, shading: str, verdict, changed: bool, change, floor, expected: set,
         factor: str | None = None) -> Row:
    conventions = verdict.method.conventions if verdict.method is not None else {}
    right = (set(conventions) == {factor} and conventions[factor] in expected) if changed else not conventions
    return Row(switch, scene.name, shading, changed, change, floor, conventions, verdict.passed, verdict.diagnosis,
               right)


def table(rows: list[Row]) -> str:
    """The README's lines: per switch, the cases it changes and what the verdicts name there, and elsewhere."""
    lines = ["| switch | cases it changes | named there | where it changes nothing |", "|---|---|---|---|"]
    for switch in dict.fromkeys(r.switch for r in rows):
        mine = [r for r in rows if r.switch == switch]
        changed = [r for r in mine if r.changed]
        named = sorted({", ".join(f"{k} = {v}" for k, v in r.conventions.items()) or "nothing" for r in changed})
        quiet = [r for r in mine if not r.changed]
        quiet_words = "–" if not quiet else (
            f"nothing named; {sum(r.passed for r in quiet)} of {len(quiet)} pass"
            if not any(r.conventions for r in quiet) else "a factor named")
        wrong = sum(not r.right for r in mine)
        lines.append(f"| `{switch}` | {len(changed)} of {len(mine)} | {'; '.join(named) or '–'}"
                     f"{f' ({wrong} wrong)' if wrong else ''} | {quiet_words} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="+", help="scene files or names (default: the canonical scenes)")
    parser.add_argument("--switches", nargs="+", choices=[s.name for s in SWITCHES], help="default: all")
    parser.add_argument("--out", type=Path, default=Path("out/conventions"))
    parser.add_argument("--cache", type=Path, help="references rendered and cached here instead of the committed "
                                                   "set (for scenes outside it)")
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
