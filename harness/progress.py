"""Progress of long work deep in the libraries, for callers that cannot pass a callback down to it.

Reading a 4.5M-triangle OBJ takes a minute, and it happens wherever a scene's mesh is first needed (planning,
rendering, validating), many calls below the command that asked. A function that can take a ``progress``
callback takes one; what such a read reports without one goes to :func:`current`: the callback a caller set
for the block with :func:`reporting` (the command line: stderr), or nowhere. Pure Python, imports nothing.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from contextvars import ContextVar

_sink: ContextVar[Callable[[str], None] | None] = ContextVar("harness_progress", default=None)


@contextlib.contextmanager
def reporting(progress: Callable[[str], None] | None) -> Iterator[None]:
    """Send the progress messages of the work done inside the block to ``progress`` (None: nowhere)."""
    token = _sink.set(progress)
    try:
        yield
    finally:
        _sink.reset(token)


def current() -> Callable[[str], None] | None:
    """Where progress messages go now: the callback of the innermost :func:`reporting` block, or None."""
    return _sink.get()
