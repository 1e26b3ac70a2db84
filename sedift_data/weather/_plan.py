"""Request planning helpers: merge hour ranges, turn days into spans, print hour runs."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from sedift_data.weather.history import hour_to_datetime

__all__ = ["day_spans", "hour_runs", "merge_ranges"]


def _iso(hour: int) -> str:
    return hour_to_datetime(hour).strftime("%Y-%m-%dT%H:%MZ")


def hour_runs(hours: Sequence[int]) -> str:
    """``[1,2,3,7]`` -> ``"h1..h3, h7"`` (as ISO times); sorted input."""
    out: list[str] = []
    start = prev = hours[0]
    for h in [*hours[1:], None]:
        if h is not None and h == prev + 1:
            prev = h
            continue
        out.append(_iso(start) if start == prev else f"{_iso(start)}..{_iso(prev)}")
        if h is not None:
            start = prev = h
    return ", ".join(out)


def day_spans(
    days: Iterable[int], *, merge_gap_days: int, max_span_days: int
) -> list[tuple[int, int]]:
    """Day numbers -> inclusive ``(first, last)`` spans.

    Days at most ``merge_gap_days`` apart share a span (fetching the few days between costs
    nothing: one request weighs the same up to ~140 days); spans are split at
    ``max_span_days``.
    """
    ordered = sorted(set(days))
    spans: list[list[int]] = []
    for d in ordered:
        if spans and d - spans[-1][1] <= merge_gap_days:
            spans[-1][1] = d
        else:
            spans.append([d, d])
    out = []
    for a, b in spans:
        while b - a + 1 > max_span_days:
            out.append((a, a + max_span_days - 1))
            a += max_span_days
        out.append((a, b))
    return out


def merge_ranges(ranges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Inclusive ``(first, last)`` ranges -> sorted, with overlapping/adjacent ones merged."""
    out: list[list[int]] = []
    for a, b in sorted(ranges):
        if out and a <= out[-1][1] + 1:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]
