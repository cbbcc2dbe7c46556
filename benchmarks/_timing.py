"""Timing shared by the benchmark scripts."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping


def interleaved_times(cases: Mapping[str, Callable[[], object]], repeats: int,
                      number: int) -> dict[str, list[float]]:
    """Microseconds per call of each case, one entry per repeat; the cases take turns in
    every repeat, so that a noisy moment of the machine hits them all alike."""
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, fn in cases.items():
            start = time.perf_counter()
            for _ in range(number):
                fn()
            times[name].append((time.perf_counter() - start) / number * 1e6)
    return times
