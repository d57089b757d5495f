"""Binomial confidence intervals for success rates.

40 grasps per hand move a success rate in 2.5-point steps; at 70 % one standard error is about 7 points and the
95 % interval spans 54.6-81.9 %. The Wilson score interval stays inside [0, 1] and behaves at 0 % and 100 %, where the normal
approximation collapses to a zero-width interval.
"""

from __future__ import annotations

import math

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float | None, float | None]:
    """(low, high) Wilson score interval of a binomial proportion; (None, None) without trials."""
    if trials <= 0:
        return None, None
    if not 0 <= successes <= trials:
        raise ValueError(f"successes {successes} outside [0, {trials}]")
    p = successes / trials
    z2 = z * z
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / (1 + z2 / trials)
    return max(0.0, centre - half), min(1.0, centre + half)
