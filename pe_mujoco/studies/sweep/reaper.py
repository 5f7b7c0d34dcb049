"""The Ray driver's death takes its local Ray instance with it.

``python reaper.py DRIVER_PID`` (started by :func:`pe_mujoco.studies.sweep.backends.start_ray`
when it starts a local instance) records, twice a second, every live descendant of the
driver (the GCS, the raylet, the dashboard and runtime-env agents, Ray's workers) with its
start time; once the driver is gone it SIGKILLs those still running and exits. Ray's own
fate-sharing stops the GCS and the raylet when a driver is SIGKILLed, but not the agents the
raylet started (``ray::DashboardAgent``, ``ray::RuntimeEnvAgent``: ~210 MB left running per
killed sweep, issue 19). The start time guards against a recycled pid. Linux only (/proc);
elsewhere it exits at once. Standard library only, run as a script: nothing of pe_mujoco or
Ray is imported here.
"""

from __future__ import annotations

import os
import signal
import sys
import time

POLL_S = 0.5


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of ``pid``, None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            text = f.read().decode(errors="replace")
    except OSError:
        return None
    fields = text[text.rfind(")") + 2 :].split()  # after the command name, which may hold spaces
    return int(fields[1]), int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """{pid: start time} of every live descendant of ``root``."""
    children: dict[int, list[int]] = {}
    start: dict[int, int] = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            st = _stat(int(name))
            if st is not None:
                children.setdefault(st[0], []).append(int(name))
                start[int(name)] = st[1]
    out, todo = {}, [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out and c != os.getpid():
                out[c] = start[c]
                todo.append(c)
    return out


def reap(driver: int) -> int:
    """Watch ``driver``; once it is gone, SIGKILL what it left running. Returns how many."""
    if not os.path.isdir("/proc"):
        return 0
    driver_start = (_stat(driver) or (0, None))[1]
    seen: dict[int, int] = {}
    while True:
        st = _stat(driver)
        if st is None or st[1] != driver_start:
            break
        seen.update(descendants(driver))
        time.sleep(POLL_S)
    n = 0
    for pid, started in seen.items():
        st = _stat(pid)
        if st is not None and st[1] == started:
            try:
                os.kill(pid, signal.SIGKILL)
                n += 1
            except OSError:
                pass
    return n


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver's Ctrl-C is not ours
    reap(int(sys.argv[1]))
