"""The evaluation's confidence intervals: gmpp_data.stats (the data side's dataset cards use them too)."""

from gmpp_data.stats import Z95, difference_interval, wilson_interval

__all__ = ["Z95", "difference_interval", "wilson_interval"]
