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


class DiskFull(UserError):
    """The disk (or the quota) filled while a run wrote its files: one line naming the folder
    and how far it got; ``folder``, ``samples`` (the control samples already written) and
    ``strerror`` tell the caller, which keeps those samples
    (pe_mujoco.engines.mujoco.serial.LogSpill, pe_mujoco.studies.runs)."""

    def __init__(self, message: str, folder, samples: int, strerror: str) -> None:
        super().__init__(message)
        self.folder, self.samples, self.strerror = folder, samples, strerror
