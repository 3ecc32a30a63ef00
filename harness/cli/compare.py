"""``harness compare``: a test image against a reference, per mask; thresholds exit 1."""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from harness.cli.console import EXIT_FAILED, EXIT_OK, check_output_dir, print_json, table, translated
from harness.errors import UserError
from harness.text import fmt


def _available(masks) -> str:
    return ", ".join(["all", *masks])


def cmd_compare(args) -> int:
    from harness.imageio import read_image

    # The images are read on a thread while the metrics import and the arguments are checked here: OpenEXR
    # decodes without the GIL, so the two overlap (0.6 s of a 1920x1080 compare). The reader captures file
    # descriptors 1 and 2 while it reads (harness.imageio), so nothing is printed until it is done.
    reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="harness-compare-read")
    try:
        reads = [reader.submit(read_image, path) if Path(path).is_file() else None for path in (args.ref, args.test)]
        from harness.metrics import compare, standard_masks, write_error_maps
        from harness.metrics.perceptual import hdr_exposures
        from harness.metrics.thresholds import IMAGE_METRICS, check_metric, check_thresholds, parse_thresholds

        with translated(thresholds="--fail-above", metrics="--metric"):
            thresholds = parse_thresholds(args.fail_above)
            # A threshold's metric is computed even where --metric does not list it: the threshold asks for it.
            metrics = list(dict.fromkeys((args.metric or list(IMAGE_METRICS)) + [t[0] for t in thresholds]))
            for name in metrics:
                check_metric(name)
        for path, read in zip((args.ref, args.test), reads, strict=True):
            if read is None:
                raise UserError(f"{path}: no such image file")
        if args.error_maps:
            check_output_dir(args.error_maps, "--error-maps")
        (ref, ref_aovs), (test, _) = (read.result() for read in reads)
        # Nothing holds on to the test's AOVs (140 MB at 1920x1080), which are not compared.
        del reads, _
    finally:
        reader.shutdown(cancel_futures=True)
    if ref.shape != test.shape:
        raise UserError(f"{args.test}: image is {test.shape[1]}x{test.shape[0]}, reference {args.ref} is "
                        f"{ref.shape[1]}x{ref.shape[0]}")
    try:
        masks = standard_masks(ref_aovs)
        del ref_aovs  # as much again, needed for nothing but the masks
        for option, wanted in (("--mask", args.mask or []), ("--fail-above", [t[1] for t in thresholds])):
            unknown = [m for m in wanted if m not in masks and m != "all"]
            if unknown:
                raise UserError(f"{option}: {unknown[0]!r} not available from {args.ref}; available: "
                                f"{_available(masks)}")
        if args.mask:
            masks = {k: v for k, v in masks.items() if k in args.mask}
        report = compare(ref, test, metrics=metrics, masks=masks)
        exposures = hdr_exposures(ref) if "flip_hdr" in metrics else None
        if args.error_maps:
            written = write_error_maps(Path(args.error_maps), Path(args.test).stem, ref, test)
    except ValueError as exc:
        raise UserError(_located(str(exc), args.ref, args.test)) from None
    failures = check_thresholds(report, thresholds)
    if args.json:
        out = {"ref": args.ref, "test": args.test, "masks": report, "failures": failures}
        if exposures:
            out["flip_hdr_exposures"] = exposures
        if args.error_maps:
            out["error_maps"] = {k: {f: str(p) for f, p in v.items()} for k, v in written.items()}
        print_json(out)
    else:
        # One column per mask, one row per metric: masks are few, metrics many.
        rows = [["pixels", *(row["count"] for row in report.values())]]
        rows += [[m, *(fmt(row.get(m)) for row in report.values())] for m in metrics]
        table(f"{args.test} vs {args.ref}", ["metric", *report], rows)
        if exposures:
            print(f"flip_hdr: exposures {exposures['startExposure']:.2f} to {exposures['stopExposure']:.2f} stops "
                  f"({exposures['numExposures']}), from the {exposures['pixels']} pixels of {args.ref} that are not "
                  "black")
        for f in failures:
            print(f"FAIL {f}", file=sys.stderr)
    return EXIT_FAILED if failures else EXIT_OK


def add_commands(sub, Parser) -> None:
    c = sub.add_parser("compare", help="compare a test image with a reference, per mask")
    c.add_argument("ref", help="reference EXR (its AOVs give the masks)")
    c.add_argument("test", help="test image (.exr, .png or .npy)")
    c.add_argument("--metric", action="append", help="metric to compute (repeatable; default: the standard set)")
    c.add_argument("--mask", action="append", help="restrict to these masks (repeatable; default: all available)")
    c.add_argument("--fail-above", action="append", default=[], metavar="METRIC[@MASK]=VALUE",
                   help="exit 1 when the metric is above VALUE (below, for psnr and ssim)")
    c.add_argument("--error-maps", metavar="DIR", help="write EXR + PNG heat maps of the error here")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_compare)


def _located(message: str, ref: str, test: str) -> str:
    """A metric's message about ``image_true`` / ``image_test`` (its parameters) as one about the file."""
    for name, path in (("image_true", ref), ("image_test", test)):
        if message.startswith(name + " "):
            return f"{path}: {message[len(name) + 1:]}"
    return f"{test}: {message}"
