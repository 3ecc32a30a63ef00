#!/usr/bin/env python3
"""The harness's own rasterizer behind the external-renderer protocol of ``harness validate``: a protocol check.

It passes ``harness validate`` by construction (the default thresholds are calibrated on this rasterizer with
these defaults), so it tests the export, the command runner and the image readers end to end, not accuracy.

    harness validate --cmd "python examples/harness_raster.py {scene} {out} --shading {shading}"

It reads the exported ``scene.json``, renders the scene file it was exported from at the exported resolution
(after checking that this is the very scene exported: same content hash) and writes ``{out}`` as EXR (RGB
and AOVs), PNG (8-bit sRGB) or ``.npy`` (float32 linear RGB), whichever its extension says.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scene", type=Path, help="scene.json of a `harness export` folder")
    parser.add_argument("out", type=Path, help="output image: .exr, .png or .npy")
    parser.add_argument("--shading", choices=("flat", "gouraud", "phong"), default="phong")
    parser.add_argument("--interp", choices=("screen", "perspective"), default="screen")
    args = parser.parse_args(argv)

    from harness.export import source_file
    from harness.imageio import write_exr_image, write_png_preview
    from harness.raster import render
    from harness.scene import load_scene

    exported = json.loads(args.scene.read_text())
    source = source_file(args.scene, exported)  # source.file is relative to the folder of scene.json
    scene = load_scene(source)
    size = exported["image"]
    camera = dataclasses.replace(scene.camera, width=size["width"], height=size["height"])
    scene = dataclasses.replace(scene, camera=camera)
    if scene.content_hash() != exported["source"]["content_hash"]:
        parser.error(f"{source} changed since {args.scene} was exported; export it again")
    result = render(scene, shading=args.shading, interp=args.interp)
    suffix = args.out.suffix.lower()
    if suffix == ".exr":
        write_exr_image(args.out, result.rgb, result.aovs)
    elif suffix == ".png":
        write_png_preview(args.out, result.rgb)
    elif suffix == ".npy":
        with open(args.out, "wb") as stream:
            np.save(stream, result.rgb)
    else:
        parser.error(f"{args.out}: write .exr, .png or .npy")
    return 0


if __name__ == "__main__":
    sys.exit(main())
