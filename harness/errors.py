"""Errors a user can fix. The CLI prints them on one line, without a traceback, and exits with status 2."""


class UserError(Exception):
    """A mistake in the user's input (a scene file, a CLI argument, an image): exit status 2."""


class SceneError(UserError, ValueError):
    """An invalid scene file. ``str()`` is ``FILE: KEY.PATH: problem`` as the CLI prints it."""

    def __init__(self, file: str, key: str, message: str):
        self.file, self.key, self.message = str(file), key, message
        where = f"{self.file}: {key}: " if key else f"{self.file}: "
        super().__init__(where + message)


class ParameterError(UserError, ValueError):
    """A bad value for a parameter of a library function: ``str()`` is ``PARAMETER: problem`` (or
    ``PARAMETER VALUE: problem`` when the value is named).

    Libraries name their own parameters (``executor``, ``output_format``); the command line reports the error
    under the flag that set that parameter (``--executor: …``), a Python caller sees the name it passed.
    """

    def __init__(self, parameter: str, message: str, *, value: str | None = None):
        self.parameter, self.message, self.value = parameter, message, value
        super().__init__(self.under(parameter))

    def under(self, name: str) -> str:
        """The error as reported under ``name`` (the parameter's, or a flag's)."""
        return f"{name} {self.value}: {self.message}" if self.value is not None else f"{name}: {self.message}"
