"""The evader's command against a team of pursuers (issue 21), once per control step.

The rules themselves are controllers.team's (``nearest`` with hysteresis, ``weighted``); this
is how a MuJoCo episode applies them: at every control sample k, on the *measured* errors of
every pair (the ranges the evader's sensors give; the true ones without pose noise), so the
``nearest`` rule's target can switch only at a control sample (resolution: the control
period, 10 ms at 100 Hz) and holds over the interval until the next. The kinematic reference
locates the same switches as events; a MuJoCo switch lags it by up to one control period.
No theorem covers either rule.

``command(i)`` gives the evader's (v m/s, omega rad/s) against pair i: its law (role
evasion) or its strategy (role pursuit) on pair i's errors. With one pursuer the rule is the
identity (pair 0's command, target 0), so a one-on-one run computes what it always did.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers.team import nearest_target, weighted_command

Command = Callable[[int], tuple[float, float]]


def _nearest(command: Command, rhos, target, hysteresis):
    target = nearest_target(rhos, target, hysteresis)
    v, w = command(target)
    return v, w, target


def _weighted(command: Command, rhos, target, hysteresis):
    vs, ws = zip(*(command(i) for i in range(len(rhos))), strict=True)
    v, w = weighted_command(np.array(vs), np.array(ws), np.array(rhos))
    return float(v), float(w), -1


#: {rule: function(command, rhos, target, hysteresis) -> (v, omega, target)}: the rules of
#: controllers.team.THREAT_RULES (target -1 under ``weighted``, which reacts to all).
THREAT_RULES = {"nearest": _nearest, "weighted": _weighted}


def evader_command(rule: str, hysteresis: float, command: Command, rhos, target: int | None):
    """(v m/s, omega rad/s, target) of the evader at one control sample.

    Args:
        rule: ``team.evader_rule``; hysteresis: ``team.hysteresis`` (dimensionless).
        command: the evader's command against pair i (see the module docstring).
        rhos: every pair's (measured) range (m), pursuer order.
        target: the target of the previous sample (None at k = 0).
    """
    if len(rhos) == 1:
        v, w = command(0)
        return v, w, 0
    return THREAT_RULES[rule](command, rhos, target, hysteresis)
