"""Schedules for the importance-sampling exponent beta over a run.

Schaul et al. (2015) anneal beta from beta_0 to 1 so that the updates become unbiased near the end
of training; the report's Figure 1 compares ``constant:0``, ``linear:0:1`` and ``linear:0.6:1``, and
its discussion proposes ``linear:0:0.1`` for short runs.
"""

from __future__ import annotations

from dataclasses import dataclass

SCHEDULE_FORMS = "'constant:B' or 'linear:B0:B1' with every B in [0, 1]"


@dataclass(frozen=True)
class BetaSchedule:
    """beta(t) = start + (end - start) * min(1, t / total_steps)."""

    start: float
    end: float

    def __call__(self, step: int, total_steps: int) -> float:
        frac = min(1.0, step / total_steps) if total_steps > 0 else 1.0
        return self.start + (self.end - self.start) * frac


def parse_schedule(spec: str) -> BetaSchedule:
    """Parse ``constant:B`` or ``linear:B0:B1``; raise ``ValueError`` naming the allowed forms."""
    if not isinstance(spec, str):
        raise TypeError(f"beta_schedule must be a string, {SCHEDULE_FORMS}; got {spec!r}")
    kind, _, rest = spec.partition(":")
    try:
        values = [float(v) for v in rest.split(":")] if rest else []
    except ValueError:
        values = None
    expected = {"constant": 1, "linear": 2}.get(kind)
    if expected is None or values is None or len(values) != expected:
        raise ValueError(f"beta_schedule must be {SCHEDULE_FORMS}, got {spec!r}")
    if not all(0.0 <= v <= 1.0 for v in values):
        raise ValueError(f"beta_schedule values must lie in [0, 1], got {spec!r}")
    return BetaSchedule(values[0], values[-1])
