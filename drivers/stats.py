"""Per-device transaction statistics, cheap enough to read every bench tick.

Counters are plain integers; latencies of the last :data:`LATENCY_WINDOW` successful
transactions sit in a ring buffer, and beside it in a list kept sorted (one insertion and one
removal by bisection per transaction): a percentile is an index into it, so a snapshot every
tick costs no sort.
"""

from __future__ import annotations

from bisect import bisect_left, insort
from dataclasses import dataclass, fields

LATENCY_WINDOW = 512


@dataclass(frozen=True)
class StatsSnapshot:
    """One device's statistics at a moment. Latencies in seconds, of successful transactions
    from the first request to the accepted reply (retries included); NaN before any success."""

    transactions: int = 0  # calls made (each may take several attempts)
    failures: int = 0  # calls that raised after their retry budget (or an exception reply)
    retries: int = 0  # attempts beyond the first
    timeouts: int = 0  # attempts with no byte of a reply
    crc_errors: int = 0  # attempts whose reply had a bad CRC
    truncated: int = 0  # attempts whose reply stopped short
    unit_mismatches: int = 0  # attempts answered by another unit id
    malformed: int = 0  # good CRC, but wrong function, byte count or echo
    exceptions: int = 0  # Modbus exception replies
    port_errors: int = 0  # port lost or could not be opened
    skipped: int = 0  # calls given up at their deadline (a tick's bus budget), not failures
    drained_bytes: int = 0  # stale bytes discarded before a request or after a failure
    latency_p50_s: float = float("nan")
    latency_p95_s: float = float("nan")
    latency_p99_s: float = float("nan")
    latency_max_s: float = float("nan")

    def as_dict(self) -> dict[str, float | int]:
        """Field name -> value, e.g. for one ``/bench/loop`` message."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


COUNTERS = tuple(f.name for f in fields(StatsSnapshot) if not f.name.startswith("latency_"))


class DeviceStats:
    """Mutable counters of one device; :meth:`snapshot` gives a frozen copy."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self._latencies: list[float] = []  # the ring, in arrival order
        self._ordered: list[float] = []  # the same values, sorted
        self._next = 0

    def count(self, name: str, n: int = 1) -> None:
        self.counts[name] += n

    def record_latency(self, seconds: float) -> None:
        ordered = self._ordered
        if len(self._latencies) < LATENCY_WINDOW:
            self._latencies.append(seconds)
        else:
            oldest = self._latencies[self._next]
            del ordered[bisect_left(ordered, oldest)]
            self._latencies[self._next] = seconds
            self._next = (self._next + 1) % LATENCY_WINDOW
        insort(ordered, seconds)

    def _percentiles(self) -> tuple[float, float, float, float]:
        ordered = self._ordered
        if not ordered:
            nan = float("nan")
            return nan, nan, nan, nan
        last = len(ordered) - 1
        return (ordered[round(0.50 * last)], ordered[round(0.95 * last)],
                ordered[round(0.99 * last)], ordered[-1])

    def snapshot(self) -> StatsSnapshot:
        p50, p95, p99, pmax = self._percentiles()
        return StatsSnapshot(
            **self.counts,
            latency_p50_s=p50,
            latency_p95_s=p95,
            latency_p99_s=p99,
            latency_max_s=pmax,
        )
