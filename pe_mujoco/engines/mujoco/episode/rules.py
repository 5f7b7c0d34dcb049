"""How a MuJoCo episode ends, written once for every runner.

Status vocabulary (:data:`STATUSES`):
    captured        rho <= capture radius (pursuit; also an evader caught in evasion); in a
                    team (issue 21), the range of any pursuer
    safety_breach   evasion: rho <= rho_min (of any pursuer)
    contact         the evader's chassis and a pursuer's touch (without pass-through): a
                    physical capture in pursuit, a breach in evasion (:func:`outcome`).
                    Teammates touching is no end: the kernels record it
                    (pe_mujoco.engines.mujoco.episode.teammates)
    time_limit      the last control sample (t_final) was reached
    diverged        MuJoCo's instability warnings rose (it then resets the state to the
                    model default, both robots at the origin, which would read rho = 0 as a
                    capture) or the sampled state is not finite
    error           the physics step raised (batched runs; the message is recorded)
    interrupted     Ctrl-C ended a serial run (``pe-mujoco run``): the samples before it
                    are kept (:data:`INTERRUPTED`, not in :data:`STATUSES`: never a sweep row)
    disk_full       the disk filled while a long serial run streamed its logs: the samples
                    already on disk are kept (:data:`DISK_FULL`, never a sweep row either)

The checks run on the true (not the measured) state at each control sample k, in one order
(:func:`end_status`): diverged, captured, safety_breach, contact, time_limit; each over the N
pairs of a team, the pair that ends the run being the nearest of those that meet the check
(the lowest index on a tie). Capture and
breach times are interpolated linearly between the two samples that bracket the crossing
(:func:`event_time`); a contact ends at its sample time.
"""

from __future__ import annotations

import mujoco
import numpy as np

CAPTURED = "captured"
SAFETY_BREACH = "safety_breach"
CONTACT = "contact"
TIME_LIMIT = "time_limit"
DIVERGED = "diverged"
ERROR = "error"
STATUSES = (CAPTURED, SAFETY_BREACH, CONTACT, TIME_LIMIT, DIVERGED, ERROR)
#: A serial run stopped by Ctrl-C (``Episode.run(interruptible=True)``, ``pe-mujoco run``):
#: the samples computed so far are kept. Never a sweep row's status.
INTERRUPTED = "interrupted"
#: A streamed serial run whose logs could not be written (ENOSPC, EDQUOT): it ends with the
#: samples already written (pe_mujoco.engines.mujoco.serial.LogSpill). Never a sweep row's.
DISK_FULL = "disk_full"

_W = mujoco.mjtWarning
#: MuJoCo warnings after which it has reset the simulation (or rejected a control).
DIVERGENCE_WARNINGS = tuple(
    int(w) for w in (_W.mjWARN_BADQPOS, _W.mjWARN_BADQVEL, _W.mjWARN_BADQACC, _W.mjWARN_BADCTRL)
)
#: Chassis contact is only looked for below the robot's contact distance (the chassis boxes'
#: diagonal, RobotSpec.contact_distance_m) plus this margin (m): above it the boxes cannot
#: touch. The plan holds the sum (EpisodePlan.contact_range).
CONTACT_MARGIN_M = 0.05


def end_status(plan, k: int, rhos, diverged: bool, touching) -> tuple[str | None, int | None]:
    """The status the episode ends with at control sample k and the pair (pursuer index)
    that ends it, or (None, None) to go on (the pair is None for diverged and time_limit).

    Args:
        plan: the EpisodePlan.
        k: control sample index; rhos: the true range (m) of every pair at it, pursuer order
            (one for the one-on-one game).
        diverged: :func:`diverged` of the state at sample k.
        touching: touching(i) returns True when pursuer i's chassis touches the evader's
            (called only when contact can end the run and rho_i is below the plan's
            contact_range).
    """
    if diverged:
        return DIVERGED, None
    rho, i = min(rhos), 0
    if len(rhos) > 1:
        i = rhos.index(rho)
    if rho <= plan.capture_radius:
        return CAPTURED, i
    if rho <= plan.breach_level:
        return SAFETY_BREACH, i
    if plan.stop_on_contact:
        order = (0,) if len(rhos) == 1 else sorted(range(len(rhos)), key=rhos.__getitem__)
        for j in order:  # nearest first
            if rhos[j] < plan.contact_range and touching(j):
                return CONTACT, j
    if k >= plan.last_step:
        return TIME_LIMIT, None
    return None, None


def event_time(plan, status: str | None, k: int, rho_prev: float, rho: float) -> float | None:
    """The event's time (s): capture / breach interpolated between samples k-1 and k, a
    contact at sample k, None for the other statuses."""
    t = plan.time(k)
    if status == CONTACT:
        return t
    if status not in (CAPTURED, SAFETY_BREACH):
        return None
    if k == 0 or rho_prev == rho:
        return t
    level = plan.capture_radius if status == CAPTURED else plan.breach_level
    s = (rho_prev - level) / (rho_prev - rho)
    return t - plan.control_dt + min(1.0, max(0.0, s)) * plan.control_dt


def outcome(status: str | None, role: str) -> tuple[bool, bool]:
    """(captured, breached) of an end status for the agent's role: a chassis contact is a
    capture in pursuit and a breach in evasion."""
    captured = status == CAPTURED or (status == CONTACT and role == "pursuit")
    breached = status == SAFETY_BREACH or (status == CONTACT and role == "evasion")
    return captured, breached


def diverged(finite: bool, counts) -> bool:
    """True when the sampled state is not finite or a divergence warning's counter is
    non-zero; ``counts`` are the counters of DIVERGENCE_WARNINGS, in that order."""
    return not finite or any(c > 0 for c in counts)


def divergence_message(finite: bool, counts) -> str:
    """A one-line reason for a 'diverged' status (``counts`` as for :func:`diverged`)."""
    names = [_W(w).name for w, c in zip(DIVERGENCE_WARNINGS, counts, strict=True) if c > 0]
    return "MuJoCo " + ", ".join(names) if names else "non-finite state"


def chassis_touch(data, geom_p: int, geom_e: int) -> bool:
    """True when MjData ``data`` holds a contact between the two chassis geoms."""
    n = data.ncon
    if n == 0:
        return False
    g1 = data.contact.geom1[:n]
    g2 = data.contact.geom2[:n]
    return bool(np.any(((g1 == geom_p) & (g2 == geom_e)) | ((g1 == geom_e) & (g2 == geom_p))))
