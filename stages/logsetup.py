"""Logging set-up for the CLI (library code only calls ``logging.getLogger(__name__)``)."""

from __future__ import annotations

import logging


def configure(verbosity: int) -> None:
    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
