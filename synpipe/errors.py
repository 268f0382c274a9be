"""Exception hierarchy.

Every error caused by the user's input (a file, a config value, a recording) is a
:class:`SynpipeError`.  The CLI is the only place that catches them; it prints
``error: <message>`` on one line and exits non-zero.  Any other exception is a bug
in synpipe and keeps its traceback.
"""

from __future__ import annotations


class SynpipeError(Exception):
    """Root of all errors caused by user input."""


class FormatError(SynpipeError):
    """A raw file does not follow its format.

    The message names the file and the line or frame, what was expected and what
    was found: ``motion.xml:frame 12: expected 14 values in JointPosition, got 13``.
    """


class CalibrationError(SynpipeError):
    """Raw sensor values cannot be mapped to joint angles."""


class ConfigError(SynpipeError):
    """A configuration file or option is invalid."""


class StageError(SynpipeError):
    """A stage cannot process its inputs (too short recording, empty split, ...)."""


class DataError(SynpipeError, ValueError):
    """The numerics (:mod:`synpipe.core`) were given data they cannot work on: too few frames, a
    wrong shape, values that are not finite.

    A :class:`ValueError` too, so that code written for scikit-learn and numpy (an estimator
    check, ``GridSearchCV``'s error handling) sees the error it expects; a stage lets it through
    to the runner like any :class:`SynpipeError`.
    """


class LockError(SynpipeError):
    """The workspace is held by another synpipe process."""
