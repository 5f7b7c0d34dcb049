"""The written contract of a law and of an opponent strategy (typing Protocols).

A **law** (the agent: controllers.pursuit.PursuitLaw, controllers.evasion.EvasionLaw,
controllers.baselines) and a **strategy** (the opponent: controllers.strategies) are frozen
dataclasses (hashable: the batched kernel groups equal ones into one numpy call) with

    command(t, rho, delta, gamma) -> (v m/s, omega rad/s)

on the relative polar errors of eq. (2) (continuous representatives), vectorised: scalars in,
floats out; arrays in, arrays out, elementwise equal to the scalar calls. An optional
``command_scalar`` with the same signature takes and returns plain floats (the simulation hot
loop). A law also accepts ``opponent_speed=`` (m/s, the measured speed replacing the nominal
one) and gives its reorientation error (rad) for logs; a strategy gives ``omega_bound``
(rad/s), the largest |omega| it can command (the theorems need it <= omega_M).
tests/test_registry.py checks every registered law and strategy against this contract.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class Law(Protocol):
    def command(self, t, rho, delta, gamma, opponent_speed=None): ...

    def reorientation_error(self, rho, delta, gamma): ...


@runtime_checkable
class Strategy(Protocol):
    @property
    def omega_bound(self) -> float: ...

    def command(self, t, rho, delta, gamma): ...
