"""The paper's mathematics in pure numpy: laws, guarantees, opponents, wheel mapping.

Never imports mujoco, dm_control, rerun or mediapy (a test enforces it).
"""

from controllers.angles import PolarErrors, PolarTracker, polar_errors_wrapped, wrap_to_pi
from controllers.evasion import EvasionGains, EvasionLaw, evasion_law
from controllers.pursuit import PursuitGains, PursuitLaw, pursuit_law

__all__ = [
    "EvasionGains",
    "EvasionLaw",
    "PolarErrors",
    "PolarTracker",
    "PursuitGains",
    "PursuitLaw",
    "evasion_law",
    "polar_errors_wrapped",
    "pursuit_law",
    "wrap_to_pi",
]
