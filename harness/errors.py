"""Errors a user can fix, and warnings. The CLI prints either on one line, without a traceback; errors exit
with status 2."""

import functools
import sys


class UserError(Exception):
    """A mistake in the user's input (a scene file, a CLI argument, an image): exit status 2."""


class SceneError(UserError, ValueError):
    """An invalid scene file. ``str()`` is ``FILE: KEY.PATH: problem`` as the CLI prints it."""

    def __init__(self, file: str, key: str, message: str):
        self.file, self.key, self.message = str(file), key, message
        where = f"{self.file}: {key}: " if key else f"{self.file}: "
        super().__init__(where + message)

    def __reduce__(self):  # rebuilt from its fields, not from str(), when pickled back from a worker process
        return type(self), (self.file, self.key, self.message)


class ParameterError(UserError, ValueError):
    """A bad value for a parameter of a library function: ``str()`` is ``PARAMETER: problem`` (or
    ``PARAMETER VALUE: problem`` when the value is named).

    Libraries name their own parameters (``executor``, ``output_format``); the command line reports the error
    under the flag that set that parameter (``--executor: …``), a Python caller sees the name it passed.
    """

    def __init__(self, parameter: str, message: str, *, value: str | None = None):
        self.parameter, self.message, self.value = parameter, message, value
        super().__init__(self.under(parameter))

    def __reduce__(self):  # rebuilt from its fields, not from str(), when pickled back from a worker process
        return functools.partial(type(self), value=self.value), (self.parameter, self.message)

    def under(self, name: str) -> str:
        """The error as reported under ``name`` (the parameter's, or a flag's)."""
        return f"{name} {self.value}: {self.message}" if self.value is not None else f"{name}: {self.message}"


class HarnessWarning(UserWarning):
    """Something the user should know that does not stop the work (e.g. a slow fallback). Libraries issue it
    with :func:`warnings.warn`; the command line shows it as one ``harness: warning: …`` line on stderr."""


def warning_line(message: str) -> str:
    """How a warning reads on stderr."""
    return f"harness: warning: {message}"


def one_line_warnings(shown):
    """A :func:`warnings.showwarning` that writes a :class:`HarnessWarning` as one :func:`warning_line` on
    stderr (no source location: the user did nothing wrong in our code) and passes others to ``shown``.

    The command line installs it for its run, and worker processes for their life, so that a warning reads
    the same wherever it was raised.
    """
    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, HarnessWarning):
            print(warning_line(str(message)), file=sys.stderr, flush=True)
        else:
            shown(message, category, filename, lineno, file, line)

    return show
