"""``python -m harness.cli …`` is ``harness …``."""

import ctypes
import sys

from harness.cli import main

status = main()
# CPython remembers a KeyboardInterrupt raised in code that an extension ran through PyRun_* (Mitsuba's, say),
# even one handled since, and after `-m` (only: an installed script exits another way) ends the process by
# SIGINT instead of with the status main returned. Running an empty string through the same API clears it.
ctypes.pythonapi.PyRun_SimpleString(b"")
sys.exit(status)
