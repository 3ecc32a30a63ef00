"""Loading our plugins: each plugin's class per Mitsuba variant, and ``mi.load_dict`` with readable errors.

Pure Python at import time (Mitsuba is imported inside the functions).
"""

from __future__ import annotations

import re
from collections.abc import Callable

from . import NAMES

# A plugin's ValueError, the last line of the traceback Mitsuba reports: every message of ours starts with the
# plugin's name.
_PLUGIN_ERROR = re.compile(rf"^ValueError: ((?:{'|'.join(map(re.escape, NAMES))}): .*)$", re.MULTILINE)
# The last line of the traceback text of a constructor that Ctrl-C (or the CLI's SIGTERM handler) stopped.
_INTERRUPTED = re.compile(r"^KeyboardInterrupt(: .*)?$", re.MULTILINE)
_DICT_NODE = re.compile(r'At dictionary node "([^"]*)"')


def load_dict(scene: dict, **kwargs):
    """``mi.load_dict``, re-raising our plugins' parameter errors as ``ValueError``.

    Mitsuba turns an exception raised in a Python plugin's constructor into a ``RuntimeError`` whose
    text holds the traceback; this finds our plugin's message in it and raises that.

    Raises
    ------
    ValueError
        ``"<plugin>: <problem> (scene node '<path>')"`` when one of our plugins rejected a parameter.
    KeyboardInterrupt
        When Ctrl-C stopped a plugin's constructor.
    RuntimeError
        Any other loading error, unchanged.
    """
    import mitsuba as mi

    try:
        return mi.load_dict(scene, **kwargs)
    except RuntimeError as error:
        text = str(error)
        if _INTERRUPTED.search(text):
            raise KeyboardInterrupt from None
        found = _PLUGIN_ERROR.search(text)
        if found is None:
            raise
        node = _DICT_NODE.search(text)
        where = f" (scene node {node.group(1)!r})" if node else ""
        raise ValueError(found.group(1) + where) from error


def per_variant(define: Callable[[], type]) -> Callable[[], type]:
    """``plugin_class()`` for a plugin module: ``define()``'s class for the active variant, built once per
    variant (the class derives from that variant's ``mi.BSDF`` / ``mi.Emitter`` / ``mi.SamplingIntegrator``)."""
    classes: dict[str, type] = {}

    def plugin_class() -> type:
        import mitsuba as mi

        variant = mi.variant()
        if variant not in classes:
            classes[variant] = define()
        return classes[variant]

    return plugin_class
