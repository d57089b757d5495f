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


def difference_interval(s1: int, n1: int, s2: int, n2: int, z: float = Z95) -> tuple[float, float, float]:
    """(difference, low, high): p1 - p2 with Newcombe's hybrid score interval (his method 10), built from the two
    Wilson intervals: the honest interval for "does row A succeed more often than row B" with independent grasps."""
    if n1 <= 0 or n2 <= 0:
        raise ValueError("both rates need trials")
    p1, p2 = s1 / n1, s2 / n2
    (l1, u1), (l2, u2) = wilson_interval(s1, n1, z), wilson_interval(s2, n2, z)
    d = p1 - p2
    return d, d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
