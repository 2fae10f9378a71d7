"""A run's estimated time in words, for the refusals of runs longer than --max-minutes."""
from __future__ import annotations


def human_duration(seconds: float) -> str:
    if seconds < 3600:
        return f"{seconds / 60:.0f} min"
    if seconds < 86400 * 2:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.0f} days"
