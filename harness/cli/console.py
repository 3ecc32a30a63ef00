"""What every verb of the command line shares: exit codes, the parser, option types, printing, and turning a
library's errors about its parameters into errors about the flags that set them.

Nothing outside :mod:`harness.cli` imports this: libraries raise :class:`harness.errors.UserError` (a
:class:`harness.errors.ParameterError` names the parameter), only the command line speaks of flags.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

from harness.errors import ParameterError, UserError, one_line_warnings, warning_line

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2, no usage block) that remembers which (sub)command parsed the
    arguments, so that a library's :class:`~harness.errors.ParameterError` can be reported under its flag, and
    that refuses an option of one value given twice (:class:`_StoreOnce`)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)  # argparse's default action, an option of one value
        self.register("action", "store", _StoreOnce)

    def error(self, message: str):
        raise UserError(f"{self.prog}: {message}")

    def parse_known_args(self, args=None, namespace=None):
        namespace, rest = super().parse_known_args(args, namespace)
        vars(namespace).pop(_StoreOnce.GIVEN, None)  # bookkeeping of this parse, not an argument
        if getattr(namespace, "parser", None) is None:  # the innermost subcommand's parser runs first
            namespace.parser = self
        return namespace, rest


class _StoreOnce(argparse.Action):
    """argparse's ``store``, refusing a second value for the same option as bad input: argparse would keep
    the last one silently (``--workers 1 --workers 2``), and either could be the one meant. Options meant to
    repeat say ``action="append"``."""

    #: The attribute of the namespace being parsed that holds the dests given so far.
    GIVEN = "_options_given"

    def __call__(self, parser, namespace, values, option_string=None):
        if option_string is not None:
            given = vars(namespace).setdefault(self.GIVEN, set())
            if self.dest in given:
                raise UserError(f"{max(self.option_strings, key=len)}: given twice "
                                f"({_as_typed(getattr(namespace, self.dest))}, {_as_typed(values)})")
            given.add(self.dest)
        setattr(namespace, self.dest, values)


def _as_typed(value) -> str:
    """An option's parsed value as it reads on the command line: a size ``(64, 48)`` as ``64x48``, the only
    tuples the options parse to."""
    return "x".join(map(str, value)) if isinstance(value, tuple) else str(value)


def flag_for(parser: argparse.ArgumentParser | None, parameter: str) -> str | None:
    """The option of ``parser`` that sets ``parameter`` (its dest), e.g. ``output_format`` -> ``--output-format``."""
    for action in getattr(parser, "_actions", ()):
        if action.dest == parameter and action.option_strings:
            return max(action.option_strings, key=len)
    return None


def reported(error: UserError, parser: argparse.ArgumentParser | None) -> str:
    """The one line to print for ``error``: a ParameterError under the flag of its parameter, where there is one."""
    if isinstance(error, ParameterError):
        flag = flag_for(parser, error.parameter)
        if flag:
            return error.under(flag)
    return str(error)


@contextlib.contextmanager
def translated(**flags: str) -> Iterator[None]:
    """Report a ParameterError about one of ``flags``' parameters under that flag (for a parameter fed by an
    option of another name, e.g. ``translated(thresholds="--fail-above")``)."""
    try:
        yield
    except ParameterError as error:
        if error.parameter in flags:
            raise UserError(error.under(flags[error.parameter])) from None
        raise


def int_option(option: str, lo: int | None = None, hi: int | None = None, *, integral_float: bool = False):
    """An argparse ``type``: an integer within [``lo``, ``hi``], else a UserError naming ``option``.

    ``integral_float`` also takes an integral number written as a float (``1e3``, ``1e5``), as help texts
    write large counts.
    """
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
            if integral_float:
                try:
                    number = float(text)
                except ValueError:
                    number = math.nan
                if math.isfinite(number) and number.is_integer():
                    value = int(number)
        if value is None:
            kind = "an integer (e.g. 1000 or 1e3)" if integral_float else "an integer"
            raise UserError(f"{option}: expected {kind}, got {text!r}")
        if lo is not None and value < lo:
            raise UserError(f"{option}: must be >= {lo}, got {value}")
        if hi is not None and value > hi:
            raise UserError(f"{option}: must be <= {hi}, got {value}")
        return value

    return parse


def float_option(option: str, lo: float | None = None, *, lo_open: bool = False):
    """An argparse ``type``: a finite number >= ``lo`` (> ``lo`` with ``lo_open``), else a UserError naming
    ``option``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise UserError(f"{option}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise UserError(f"{option}: must be a finite number, got {text}")
        if lo is not None and (value <= lo if lo_open else value < lo):
            raise UserError(f"{option}: must be {'>' if lo_open else '>='} {lo:g}, got {value:g}")
        return value

    return parse


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``"64x48"`` -> (64, 48), within the scene format's caps (:func:`harness.scene.load.check_resolution`).

    Raises
    ------
    harness.errors.UserError
        Naming ``option`` unless the text is WIDTHxHEIGHT with positive integers within the caps.
    """
    from harness.scene.load import check_resolution

    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not match or int(match[1]) < 1 or int(match[2]) < 1:
        raise UserError(f"{option}: expected WIDTHxHEIGHT with positive integers (e.g. 64x48), got {text!r}")
    width, height = int(match[1]), int(match[2])
    too_large = check_resolution(width, height)
    if too_large:
        raise UserError(f"{option}: {too_large}")
    return width, height


def add_size_options(parser: argparse.ArgumentParser, what: str = "the scene's") -> None:
    """``--size WxH`` and ``--scale F`` on ``parser``: ``args.size`` is (width, height) or None, ``args.scale``
    a factor > 0 or None; :func:`size_options` refuses the two together."""
    parser.add_argument("--size", metavar="WxH", type=parse_size,
                        help=f"render at this resolution instead of {what} own (the field of view along the "
                             "width is kept), e.g. 64x48")
    parser.add_argument("--scale", metavar="F", type=float_option("--scale", 0.0, lo_open=True),
                        help=f"multiply {what} own width and height by F (rounded, at least 1 pixel)")


def size_options(args) -> tuple[tuple[int, int] | None, float | None]:
    """``(size, scale)`` of :func:`add_size_options`; a UserError naming ``--scale`` when both are given."""
    if args.size is not None and args.scale is not None:
        raise UserError("--scale: cannot be combined with --size; give one of them")
    return args.size, args.scale


def _probe(folder: Path, option: str, path: Path) -> None:
    """Create and delete a file in ``folder``: the one test that a read-only file system, missing
    permissions and pseudo-file systems (``/sys``, ``/proc``) all fail alike."""
    try:
        descriptor, probe = tempfile.mkstemp(prefix=".harness-write-test-", dir=folder)
    except OSError as exc:
        raise UserError(f"{option}: cannot write {path}: {exc.strerror or exc} (in {folder})") from None
    os.close(descriptor)
    os.unlink(probe)


def _existing_ancestor(path: Path, option: str, original: Path) -> Path:
    """The nearest folder above ``path`` that exists; UserError when that is a file."""
    folder = path.parent
    while not os.path.lexists(folder):
        folder = folder.parent
    if not folder.is_dir():
        raise UserError(f"{option}: cannot write {original}: {folder} is a file, not a folder")
    return folder


def check_output_file(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check, without creating anything, that a file can be written at ``path``; return it as a Path.

    Missing folders above it count as creatable when the nearest existing one is a writable folder.

    Raises
    ------
    harness.errors.UserError
        Naming ``option`` when ``path`` is a folder, a folder above it is a file, or the nearest existing
        folder cannot be written.
    """
    original = Path(path)
    absolute = Path(os.path.abspath(original))
    if absolute.is_dir():
        raise UserError(f"{option}: {original} is a folder; give the name of a file to write")
    if os.path.lexists(absolute) and not absolute.is_file():
        raise UserError(f"{option}: {original} exists and is not a regular file")
    _probe(_existing_ancestor(absolute, option, original), option, original)
    return original


def check_output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check, without creating anything, that ``path`` is or can become a writable folder; return it.

    Raises
    ------
    harness.errors.UserError
        Naming ``option`` when ``path`` or a folder above it is a file, or it cannot be written.
    """
    original = Path(path)
    absolute = Path(os.path.abspath(original))
    if absolute.is_dir():
        _probe(absolute, option, original)
        return original
    if os.path.lexists(absolute):
        raise UserError(f"{option}: {original} is a file, not a folder")
    _probe(_existing_ancestor(absolute, option, original), option, original)
    return original


def scene_args(specs: list[str]) -> list[str]:
    """Scene files (or names of bundled scenes) as paths; the canonical scenes when none are given."""
    from harness.scene.catalog import scene_paths

    return [str(p) for p in scene_paths(specs)]


def plural(count: int, noun: str) -> str:
    """``1 problem``, ``2 problems``."""
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


def print_json(data) -> None:
    """``data`` on stdout as strict JSON: NaN and infinities as null (bare ``Infinity`` is not JSON), what JSON
    has no type for as its text."""
    from harness.jsonio import jsonable

    sys.stdout.write(json.dumps(jsonable(data), indent=2, sort_keys=True, default=str, allow_nan=False) + "\n")


def table(title: str, columns: list[str], rows: list[list]) -> None:
    from rich.console import Console
    from rich.table import Table

    out = Table(title=title)
    for c in columns:
        out.add_column(c)
    for r in rows:
        out.add_row(*[str(x) for x in r])
    # Not a terminal (a pipe, a CI log): no width to fit, so don't truncate the numbers to 80 columns.
    Console(width=None if sys.stdout.isatty() else 200).print(out)


def warn(message: str) -> None:
    """One line on stderr that does not change the exit status."""
    print(warning_line(message), file=sys.stderr)


def announce_raster_compiling() -> None:
    """One line on stderr before a render compiles the rasterizer's kernels (none in numba's cache yet:
    the first run after installing), so that seconds without output are not taken for a hang."""
    from harness.raster.render import kernels_cached

    if not kernels_cached():
        print("harness: compiling the rasterizer's kernels (first run only: numba caches them for every later "
              "run)…", file=sys.stderr)


@contextlib.contextmanager
def harness_warnings_as_lines() -> Iterator[None]:
    """Inside the block, a :class:`~harness.errors.HarnessWarning` is one line on stderr (as :func:`warn`
    writes); other warnings show as Python shows them."""
    with warnings.catch_warnings():
        warnings.showwarning = one_line_warnings(warnings.showwarning)
        yield
