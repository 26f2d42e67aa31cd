"""User-facing errors.

Every error a user can cause (bad file, bad config, stale artifact, ...) is an ``FgsError``
whose message is one line naming what was wrong and what was expected. The CLI prints it as
``fgs: error: <message>`` and exits non-zero; library code never prints.
"""

from __future__ import annotations

import threading

#: Set by the CLI's SIGINT/SIGTERM handler. Atomic writes check it before renaming into place, so
#: an interrupt that a C library's callback swallowed still leaves no output behind.
INTERRUPTED = threading.Event()


class FgsError(Exception):
    """Base class: a one-line, user-facing explanation of bad input."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        # Collapse to one line: the message is shown verbatim after "fgs: error:".
        super().__init__(" ".join(str(message).split()))


class ConfigError(FgsError):
    """A pipeline.yaml key is unknown, mistyped or out of range."""


class InputError(FgsError):
    """An input file is missing, unreadable or holds data of the wrong shape or values."""


class ArtifactError(FgsError):
    """An artifact is of the wrong kind, an unknown schema version, or stale."""


class NoResultError(FgsError):
    """A stage ran but its input supports no result (e.g. a cloud with no fingertip units)."""

    exit_code = 3
