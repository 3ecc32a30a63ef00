"""The ``harness`` command line: ``harness VERB [NOUN] …``, the only top layer (nothing below imports it).

Exit status: 0 = ok, 1 = a threshold or a check failed, 2 = bad input or usage (standard output closed or
unwritable included, and running out of memory: one line saying what to make smaller), 130 = interrupted
(Ctrl-C),
143 = terminated (SIGTERM, handled like Ctrl-C: worker processes stopped, temporaries removed; see
:mod:`harness.interrupts`). User mistakes are printed as one line on stderr, without a traceback, and so is
an interrupt ("harness: interrupted", "harness: terminated"), and a library's
:class:`~harness.errors.HarnessWarning` ("harness: warning: …"). A library's
:class:`~harness.errors.ParameterError` is reported under the flag that set the parameter. ``--json`` prints
machine-readable output on stdout.

One module per verb family (:data:`VERB_MODULES`), each with ``add_commands(subparsers, parser_class)`` whose
handlers take the parsed ``args`` and return an exit status; what they share is :mod:`harness.cli.console`.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys

from harness.cli.console import EXIT_OK, EXIT_USAGE, Parser, harness_warnings_as_lines, reported
from harness.errors import UserError
from harness.progress import reporting

#: The verb families, in the order ``harness --help`` lists them.
VERB_MODULES: tuple[str, ...] = tuple(f"harness.cli.{name}" for name in (
    "render", "importer", "refs", "compare", "demo", "analysis", "bench", "plan", "export", "validate", "sweep",
    "stability", "inverse"))


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="harness", description=__doc__.split("\n")[0])
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=Parser)
    for name in VERB_MODULES:
        importlib.import_module(name).add_commands(verbs, Parser)
    return parser


def _say(message: str) -> None:
    print(message, file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    from harness import interrupts

    args = None
    if sys.stdout is None:  # started with standard output closed (`>&-`): refuse before anything is written
        print("harness: standard output is closed; give it a file or /dev/null", file=sys.stderr)
        return EXIT_USAGE
    stdout = sys.stdout = _WatchedStream(sys.stdout)
    try:
        with interrupts.handled(), interrupts.unwrapped(), harness_warnings_as_lines():
            args = build_parser().parse_args(argv)
            # Long reads below the command (a huge OBJ where a scene is loaded) say so on stderr, unless the
            # output is JSON for a program.
            with reporting(None if getattr(args, "json", False) else _say):
                return args.func(args)
    except UserError as exc:
        print(reported(exc, getattr(args, "parser", None)), file=sys.stderr)
        return EXIT_USAGE
    except MemoryError as exc:
        # Exit 2, as for bad input: the work asked is what the user changes (a size within the caps can still
        # exceed a small machine's memory), and 1 would read as a failed check, a result.
        detail = f" ({exc})" if str(exc) else ""
        print(f"harness: out of memory{detail}; give a smaller --size or --scale (or fewer --ssaa, --spp samples), "
              "or free memory", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"harness: {interrupts.describe()}", file=sys.stderr)
        if interrupts.signal_received():  # a real Ctrl-C: the process is ending, let its exit handlers finish
            interrupts.ignore_further_signals()
            # ... but not the collection of every object at exit, which would delay the end by a second (more
            # under load) once SciPy and colour are imported: the objects go with the process.
            gc.freeze()
        return interrupts.exit_status()
    except BrokenPipeError:  # e.g. `harness … --json | head`
        sys.stderr.close()
        return EXIT_OK
    except OSError as exc:
        if not stdout.failed:  # not a write to standard output: not ours to explain
            raise
        # A write to standard output failed (`> /dev/full`): say so once; the interpreter's own flush at exit
        # would fail again, so standard output is pointed at /dev/null first.
        print(f"harness: cannot write to standard output: {exc.strerror}", file=sys.stderr)
        _discard_stdout()
        return EXIT_USAGE
    finally:
        sys.stdout = stdout.stream
        if argv is None:  # the process's own command line (``harness …``, ``python -m harness.cli …``): it ends now
            # Its objects go with it: the interpreter's exit need not collect them all (after a raster render,
            # numba's and NumPy's: 0.25-0.5 s of its wall time). A caller's process keeps its collector.
            gc.freeze()


class _WatchedStream:
    """A text stream that remembers whether a write to it failed (and is otherwise the stream itself)."""

    def __init__(self, stream):
        self.stream, self.failed = stream, False

    def write(self, text: str) -> int:
        try:
            return self.stream.write(text)
        except OSError:
            self.failed = True
            raise

    def flush(self) -> None:
        try:
            self.stream.flush()
        except OSError:
            self.failed = True
            raise

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


def _discard_stdout() -> None:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
