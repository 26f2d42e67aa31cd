"""Injected randomness: every generator derives from the root seed and a named stream.

``run_rng(seed, "plan", i)`` is run i's generator for the plan stage: the same (seed, stream, i)
always gives the same sequence, and different runs or stages never share a sequence.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream_id(name: str) -> int:
    """A stable 32-bit integer for a stream name (crc32, not Python's salted hash)."""
    return zlib.crc32(name.encode("utf-8"))


def run_rng(seed: int, stream: str, index: int = 0) -> np.random.Generator:
    """The generator of run ``index`` of ``stream`` under root ``seed``."""
    return np.random.default_rng([int(seed), stream_id(stream), int(index)])
