"""The exception family of minitaxis.

Every error raised on purpose by minitaxis derives from :class:`MinitaxisError`
and, where one fits, from the builtin it resembles, so callers may catch either
(``except ValueError`` keeps working). Messages carry the offending value
(``!r``) and say what was expected.

MicroPython cannot derive a class from two native exception types; there each
error keeps only its builtin base (``ValueError``, ``OSError``), which is what
code on a board catches anyway.
"""


class MinitaxisError(Exception):
    """Base of every error minitaxis raises on purpose."""


def install_hint(extra):
    """How to install the pip extra ``extra``: from the clone of the repository, since
    minitaxis is not on the package index (another machine installs the wheel that
    ``pip wheel --no-deps .`` builds in the clone)."""
    return "pip install -e '.[%s]' in the minitaxis repository" % extra


def _bases(builtin):
    try:
        type("_Probe", (MinitaxisError, builtin), {})
    except TypeError:  # MicroPython: instance lay-out conflict
        return (builtin,)
    return (MinitaxisError, builtin)


_VALUE = _bases(ValueError)
_OS = _bases(OSError)

BadParameter = type("BadParameter", _VALUE, {
    "__doc__": "A parameter is out of range, non-finite or of the wrong type."})
BadReading = type("BadReading", _VALUE, {
    "__doc__": "A sensor reading is not a finite real number; the learner is unchanged."})
CheckpointError = type("CheckpointError", _VALUE, {
    "__doc__": "A checkpoint file is unreadable or does not match the requested run."})
OutputError = type("OutputError", (BadParameter,), {
    "__doc__": "An output file cannot be this command's own (another run's, the same file as "
               "another output, not a regular file); nothing was written."})
SensorError = type("SensorError", _OS, {
    "__doc__": "A sensor could not deliver a fresh reading."})
DriveError = type("DriveError", _OS, {
    "__doc__": "The drive could not be commanded or did not answer."})


class UsageError(MinitaxisError):
    """A usage error (a malformed option, spec or setting): the commands print it as one
    line and exit with status 2. Here, not in the CLI, so that adapters (``hal``) can raise
    it without importing the CLI; ``minitaxis.cli.options.UsageError`` is the same class."""


class SensorNotFound(SensorError):
    """No sensor (or the wrong chip) answered where one was expected."""


class SensorSaturated(SensorError):
    """The sensor's counts hit their maximum; the reading would be wrong."""


class SensorTimeout(SensorError):
    """The sensor did not deliver a reading in time."""


class StaleReading(SensorError):
    """The newest reading available is older than allowed."""
