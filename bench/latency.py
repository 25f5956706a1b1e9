"""Latency figures the benchmarks print: the median and the 99th percentile of a sample, in ms."""

from __future__ import annotations

import statistics


def summary(ms: list[float]) -> dict:
    ordered = sorted(ms)
    return {"n": len(ms), "median_ms": round(statistics.median(ordered), 3),
            "p99_ms": round(ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))], 3)}
