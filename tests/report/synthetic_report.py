"""A synthetic report: real PNG/EXR files (a shaded disc and flat/Gouraud/Phong stand-ins) and its model,
and a parser of the written page."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np

from harness import imageio
from harness.report.viewer import write_viewer_data

# Pixel art, like the project's small renders: shown enlarged and pixelated.
WIDTH, HEIGHT = 64, 48
# Wider than PIXEL_ART_MAX_WIDTH: a plot-like figure that is scaled smoothly.
PLOT_WIDTH, PLOT_HEIGHT = 400, 160


def shaded_disc(levels: int | None = None) -> np.ndarray:
    """A Lambert-shaded disc on black, linear RGB; ``levels`` quantises the shading like flat facets would."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    u, v = (x + 0.5 - WIDTH / 2) / (HEIGHT * 0.45), (y + 0.5 - HEIGHT / 2) / (HEIGHT * 0.45)
    inside = u**2 + v**2 < 1
    normal_z = np.sqrt(np.clip(1 - u**2 - v**2, 0, 1))
    cosine = np.clip(0.3 * -u + 0.4 * -v + np.sqrt(1 - 0.25) * normal_z, 0, 1)
    if levels is not None:
        cosine = np.round(cosine * levels) / levels
    return np.where(inside[..., None], cosine[..., None] * np.array([0.8, 0.5, 0.3]), 0.0)


def heat_map(error: np.ndarray) -> np.ndarray:
    """Error magnitude as a black-red-yellow ramp (linear RGB)."""
    magnitude = np.abs(error).mean(axis=-1)
    scaled = np.clip(magnitude / max(magnitude.max(), 1e-9), 0, 1)
    return np.stack(
        [np.clip(2 * scaled, 0, 1), np.clip(2 * scaled - 1, 0, 1), np.zeros_like(scaled)], axis=-1
    )


def metrics_of(reference: np.ndarray, render: np.ndarray, masks: dict[str, np.ndarray]) -> dict:
    rows = {}
    for name, mask in masks.items():
        difference = np.abs(render - reference)[mask]
        count = int(mask.sum())
        rows[name] = {
            "count": count,
            "mean_abs": float(difference.mean()) if count else None,
            "max_abs": float(difference.max()) if count else None,
            "psnr": float(-10 * np.log10(max((difference**2).mean(), 1e-12))) if count else None,
            "z_test": {"consistent": bool(difference.max() < 0.01) if count else None, "rejected": 3},
        }
    return rows


def viewer_aovs(reference: np.ndarray, covered: np.ndarray) -> dict[str, np.ndarray]:
    """AOV channels as a reference EXR holds them: a colour term, a depth and an object id."""
    y, _ = np.mgrid[0:HEIGHT, 0:WIDTH]
    return {
        "diffuse.R": reference[..., 0],
        "diffuse.G": reference[..., 1],
        "diffuse.B": reference[..., 2],
        "depth": np.where(covered, 2.0 + y / HEIGHT, np.inf),
        "object_id": covered.astype(np.float32),
    }


def build_report(out_dir: Path, *, viewers: bool = False) -> dict:
    """Write the images of a two-scene report into ``out_dir`` and return its model; with ``viewers``, each
    scene has a viewer too (float16 data of the reference, its renders, AOVs and masks, and an error map)."""
    reference = shaded_disc()
    renders = {
        "flat": shaded_disc(levels=4),
        "gouraud": shaded_disc(levels=16),
        "phong": shaded_disc(levels=64),
    }
    covered = reference.sum(axis=-1) > 0
    masks = {"all": np.ones_like(covered), "covered": covered, "empty": np.zeros_like(covered)}
    scenes = []
    for scene in ("Disc A", "Disc B"):
        folder = out_dir / scene.replace(" ", "_")
        folder.mkdir()
        imageio.write_png_preview(folder / "reference.png", reference)
        imageio.write_exr_image(
            folder / "reference.exr", reference, {"object_id": covered.astype(np.float32)}
        )
        entries = []
        for label, image in renders.items():
            imageio.write_png_preview(folder / f"{label}.png", image)
            imageio.write_exr_image(folder / f"{label}.exr", image)
            imageio.write_png_preview(folder / f"{label}_error.png", heat_map(image - reference))
            entries.append(
                {
                    "label": label,
                    "png": f"{folder.name}/{label}.png",
                    "exr": f"{folder.name}/{label}.exr",
                    "heatmap_png": f"{folder.name}/{label}_error.png",
                    "metrics": metrics_of(reference, image, masks),
                }
            )
        scene_model = {
            "name": scene,
            "description": "A Lambert-shaded disc; the renders quantise its shading.",
            "reference": {"png": f"{folder.name}/reference.png", "exr": f"{folder.name}/reference.exr"},
            "renders": entries,
            "heatmap_caption": "|render − reference|, black = 0, yellow = the largest error.",
        }
        if viewers:
            scene_model["viewer"] = write_viewer_data(
                out_dir,
                folder.name,
                {"reference": reference, **renders},
                aovs=viewer_aovs(reference, covered),
                masks=masks,
                error_maps={"phong": {"flip": heat_map(renders["phong"] - reference)[..., 0]}},
            )
        scenes.append(scene_model)
    ramp = np.linspace(0, 1, PLOT_WIDTH)[None, :, None] * np.ones((PLOT_HEIGHT, 1, 3))
    (out_dir / "figures").mkdir()
    imageio.write_png_preview(out_dir / "figures" / "profile.png", ramp)
    imageio.write_png_preview(out_dir / "figures" / "crop.png", reference[10:30, 10:40])
    (out_dir / "reference").mkdir()
    manifest = json.dumps({"items": ["Disc A", "Disc B"]})
    (out_dir / "reference" / "manifest.json").write_text(manifest)
    return {
        "title": "Synthetic shading report",
        "subtitle": "Test fixture",
        "generated": "2025-01-31T12:00:00+00:00",
        "intro": "First paragraph.\n\nSecond paragraph.",
        "environment": {
            "python": "3.11",
            "variant": "llvm_ad_rgb",
            "llvm": "/opt/llvm/libLLVM.so",
            "cores": 2,
        },
        "reference_set": {
            "path": "reference/",
            "manifest": "reference/manifest.json",
            "manifest_sha256": "0" * 64,
            "items": 2,
        },
        "summary": {
            "columns": ["scene", "shading", "mean_abs", "psnr"],
            "rows": [["Disc A", "flat", 0.0123, 31.5], ["Disc A", "phong", None, float("inf")]],
            "caption": "Whole-image errors.",
        },
        "metrics": {
            "mean_abs": {"label": "mean |Δ|", "better": "lower", "description": "Mean absolute difference."},
            "psnr": {"label": "PSNR", "better": "higher", "description": "Peak signal-to-noise ratio in dB."},
        },
        "scenes": scenes,
        "sections": [
            {
                "id": "mach-bands",
                "title": "Mach bands",
                "text": "Gouraud shading interpolates intensities.\n\nThe eye sees bands.",
                "figures": [
                    {"png": "figures/profile.png", "caption": "A luminance profile."},
                    {"png": "figures/crop.png", "caption": "An enlarged crop."},
                ],
                "tables": [
                    {"title": "Band contrast", "columns": ["shading", "contrast"], "rows": [["flat", 0.5]]}
                ],
            },
            {"id": "speed", "title": "Speed and accuracy", "text": "Faster is less accurate."},
        ],
    }


class PageOutline(HTMLParser):
    """What the tests check in the written HTML: section ids, TOC links, images and table cells."""

    def __init__(self, page: str):
        super().__init__()
        self.section_ids: list[str] = []
        self.toc_links: list[str] = []
        self.images: list[dict[str, str]] = []
        self.tags: list[str] = []
        self.text: list[str] = []
        self.best_cells: list[str] = []
        self._in_nav = False
        self._in_best = False
        self.feed(page)

    def handle_starttag(self, tag, attrs):
        attributes = {key: value or "" for key, value in attrs}
        self.tags.append(tag)
        if tag == "section" and "id" in attributes:
            self.section_ids.append(attributes["id"])
        if tag == "nav":
            self._in_nav = True
        if tag == "a" and self._in_nav:
            self.toc_links.append(attributes["href"])
        if tag == "img":
            self.images.append(attributes)
        if tag == "span" and attributes.get("class") == "best":
            self._in_best = True

    def handle_endtag(self, tag):
        if tag == "nav":
            self._in_nav = False
        if tag == "span":
            self._in_best = False

    def handle_data(self, data):
        self.text.append(data)
        if self._in_best:
            self.best_cells.append(data)
