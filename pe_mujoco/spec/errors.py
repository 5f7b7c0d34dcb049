"""The one base class of user errors.

Bad input (an unknown scenario or key, a value out of range, a malformed file, a wrong
action) raises a subclass of :class:`UserError` whose message names the field and the allowed
range. The command line turns exactly these into one line ``pe-mujoco: error: ...`` and exit
code 2; any other exception is a bug and shows as one (a traceback). ``UserError`` derives
from ``ValueError`` so that callers that catch ``ValueError`` keep working.
"""

from __future__ import annotations


class UserError(ValueError):
    """Invalid user input; the message names the field and the allowed values."""


class ConfigError(UserError):
    """An invalid option of the MuJoCo model (a scenario's ``[mujoco]`` table)."""


class ActionError(UserError):
    """An action given to a composer environment has the wrong shape or is out of range."""
