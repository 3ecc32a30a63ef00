"""Reference sets: a folder of Mitsuba reference images (EXR with AOVs, PNG previews), one per item (a scene in
one configuration), with a record per item and a ``manifest.json`` that gathers them; built, resumed after any
interruption, and verified against their files, their scenes and the current code.

- :mod:`harness.refs.manifest`  the layout, :class:`Item`, records and the manifest (the format rules)
- :mod:`harness.refs.worker`    :func:`render_item`: one item's images and record, in any worker process
- :mod:`harness.refs.builder`   :func:`build`: the items to render, those already done, the executors
                                (:mod:`harness.executors`), the manifest
- :mod:`harness.refs.lock`      one build at a time per set, and the stray temporaries of killed writes
- :mod:`harness.refs.verifier`  :func:`verify`: missing, changed, corrupt and stale files, strays, and with
                                ``render=True`` the images against the current code
- :mod:`harness.refs.judge`     an item rendered again against its EXR, by the error model
"""

from harness.refs.builder import build, check_executor, check_keys, reference_items
from harness.refs.lock import LOCK, remove_strays, strays
from harness.refs.manifest import (
    FORMAT_VERSION,
    ITEMS_DIR,
    MANIFEST,
    Item,
    finished_items,
    recorded_scene_file,
    recorded_size,
    sha256_file,
)
from harness.refs.verifier import Problem, verify
from harness.refs.worker import KILL_ONCE_ENV, render_item

__all__ = [
    "FORMAT_VERSION", "ITEMS_DIR", "KILL_ONCE_ENV", "LOCK", "MANIFEST", "Item", "Problem", "build", "check_executor",
    "check_keys", "finished_items", "recorded_scene_file", "recorded_size", "reference_items", "remove_strays",
    "render_item", "sha256_file", "strays", "verify",
]
