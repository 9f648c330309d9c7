"""Error types of dem-cal, each with the exit code the CLI gives it.

Messages follow one pattern: what is wrong, the rule, the value received, and
how to fix it, so that a user never needs a traceback.
"""
from __future__ import annotations


class DemCalError(Exception):
    """Base of every error dem-cal reports to a user."""

    exit_code = 1


class StudyError(DemCalError):
    """A study file (or a file it names) is invalid; nothing was written."""

    exit_code = 2

    def __init__(self, source: str, key_path: str, reason: str):
        self.source = source
        self.key_path = key_path
        self.reason = reason
        where = f"{source}: {key_path}: " if key_path else f"{source}: "
        super().__init__(where + reason)


class YadeNotFound(DemCalError):
    """YADE's Python modules cannot be imported by the configured interpreter."""

    exit_code = 3


class StudyBusy(DemCalError):
    """Another dem-cal process holds the study's run lock."""

    exit_code = 4
