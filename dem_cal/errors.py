"""Error types of dem-cal, each with the exit code the CLI gives it.

Messages follow one pattern: what is wrong, the rule, the value received, and
how to fix it, so that a user never needs a traceback.
"""
from __future__ import annotations

EXIT_RUNS_FAILED = 1  # not an error: the batch completed and some of its runs failed (their reasons are stored)


class DeprecatedName(FutureWarning):
    """A study, card or command line used a parameter or response by its old name (a declared alias); the
    value was taken under the new name, converted where the quantity changed (an angle to a coefficient)."""


class DemCalError(Exception):
    """Base of every error dem-cal reports to a user."""

    exit_code = 1


class StudyError(DemCalError):
    """A study file (or a file it names) is invalid; nothing was written."""

    exit_code = 2

    MAX_REASON = 600  # a fuzzed 900 kB value must not become a 900 kB message

    def __init__(self, source: str, key_path: str, reason: str):
        self.source = source
        if not key_path.isprintable():  # a fuzzed key with a newline or a control character in it
            key_path = key_path.encode("unicode_escape").decode("ascii")
        key_path = key_path if len(key_path) <= 200 else key_path[:160] + " ... " + key_path[-35:]
        self.key_path = key_path
        reason = " ".join(reason.split())  # one paragraph, whatever the value quoted in it
        if len(reason) > self.MAX_REASON:
            reason = reason[: self.MAX_REASON - 40] + " ... " + reason[-35:]
        self.reason = reason
        where = f"{source}: {key_path}: " if key_path else f"{source}: "
        super().__init__(where + reason)


class StageOrderError(DemCalError):
    """A stage needs the result of an earlier one (`dem-cal fit` before `calibrate`)."""

    exit_code = 2


class YadeNotFound(DemCalError):
    """YADE's Python modules cannot be imported by the configured interpreter."""

    exit_code = 3


class StudyBusy(DemCalError):
    """Another dem-cal process holds the study's run lock."""

    exit_code = 4


class QualityGateError(DemCalError):
    """A surrogate the calibration needs predicts too poorly (Q^2 below the study's threshold)."""

    exit_code = 5
