"""Shared short scenarios: the built-in cases cut to 1 s, capture at 0.1 m, pass-through."""

from __future__ import annotations

import pytest

from pe_mujoco.spec.scenarios import get_scenario

#: Overrides that make a built-in case a 1 s test episode (100 control steps).
SHORT = {"t_final": 1.0, "capture_radius": 0.1, "mujoco.pass_through": True}


@pytest.fixture
def short():
    """``short(name, **overrides)``: the built-in scenario ``name`` with SHORT applied."""

    def make(name: str, overrides: dict | None = None):
        return get_scenario(name, {**SHORT, **(overrides or {})})

    return make


#: A short pursuit whose gains meet Theorem 2 (eta_max(0.5) = 0.155, c0 omega_M/eta = 3.2 < k),
#: as a scenario file: the base of the falsify tests (test_falsify, test_nothing_lost).
SHORT_PURSUIT_TOML = """
name = "short-pursuit"
role = "pursuit"
omega_max = 0.5
capture_radius = 0.05
t_final = 16.0
[pursuer]
theta = "pi/2"
[evader]
x = 3.0
[law]
epsilon = 0.5
c0 = 1.0
c = 1.0
k = 5.0
[opponent]
kind = "constant"
speed = 1.0
[mujoco]
pass_through = true
"""


# --- the suite writes its own count and time into the README ----------------------------
#: ``make test`` sets this to the README's path: a whole-suite run whose every test passed
#: then rewrites the line between SUITE_MARKERS there (tests/test_readme.py checks its form).
SUITE_RECORD_ENV = "PE_MUJOCO_SUITE_RECORD"
SUITE_MARKERS = ("<!-- suite-run -->", "<!-- /suite-run -->")
#: What the hook writes between the markers (tests/test_readme.py parses it back).
SUITE_LINE_RE = (
    r"`make test`: (\d+) passed, (none skipped|\d+ skipped), in (\d+) min (\d+) s of test "
    r"time \((\d{4}-\d\d-\d\d) UTC, (\d+) cores, load average ([\d.]+) at the start\)"
)
_SUITE = {}


def pytest_sessionstart(session):
    import os
    import time

    _SUITE["t0"] = time.monotonic()
    _SUITE["load"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def _whole_suite(config) -> bool:
    """No selection: the configured testpaths, no -k, -m, --deselect, --lf."""
    o = config.option
    return (
        config.args_source == pytest.Config.ArgsSource.TESTPATHS
        and not o.keyword
        and not o.markexpr
        and not getattr(o, "deselect", None)
        and not getattr(o, "lf", False)
    )


def suite_line(passed: int, skipped: int, seconds: float, day: str, cores: int, load: float):
    """The README's record of a whole-suite run (the form of SUITE_LINE_RE)."""
    m, s = divmod(round(seconds), 60)
    skip = "none skipped" if not skipped else f"{skipped} skipped"
    return (
        f"`make test`: {passed} passed, {skip}, in {m} min {s} s of test time ({day} UTC, "
        f"{cores} cores, load average {load:.1f} at the start)"
    )


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """After a whole-suite run with every test passed, with PE_MUJOCO_SUITE_RECORD set:
    rewrite the README's marked line with the counts and the time of this run."""
    import datetime
    import os
    import re
    import time
    from pathlib import Path

    target = os.environ.get(SUITE_RECORD_ENV)
    if not target or exitstatus != 0 or not _whole_suite(config) or "t0" not in _SUITE:
        return
    stats = terminalreporter.stats
    passed, skipped = len(stats.get("passed", [])), len(stats.get("skipped", []))
    if not passed or stats.get("failed") or stats.get("error"):
        return
    day = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")
    line = suite_line(passed, skipped, time.monotonic() - _SUITE["t0"], day,
                      os.cpu_count() or 1, _SUITE["load"])  # fmt: skip
    path = Path(target)
    a, b = SUITE_MARKERS
    text = path.read_text() if path.is_file() else ""
    new, n = re.subn(re.escape(a) + ".*?" + re.escape(b), lambda _: a + line + b, text,
                     flags=re.S)  # fmt: skip
    if n != 1:
        terminalreporter.write_line(f"suite record: no {a} ... {b} line in {path}; not written")
        return
    if new != text:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(new)
        tmp.replace(path)
    terminalreporter.write_line(f"suite record -> {path}: {line}")
