"""Input validation shared by the control laws: one clear message naming field and range."""

from __future__ import annotations

import math


def require(name: str, value: float, ok: bool, allowed: str) -> None:
    """Raise ValueError('NAME=VALUE is out of range: allowed ALLOWED') unless ``ok``.

    Non-finite values (NaN, inf) are always rejected.
    """
    try:
        finite = math.isfinite(float(value))
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} is not a number: allowed {allowed}") from None
    if not (ok and finite):
        raise ValueError(f"{name}={value!r} is out of range: allowed {allowed}")
