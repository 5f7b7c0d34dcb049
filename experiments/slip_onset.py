"""Slip onset against its prediction, with and without the tyre (models/README.md, "Tyre").

The figures of ``tests/test_slip_onset.py``, printed: lateral onset (pursuit-case1 at
mu 0.12 and 0.2; the axle's lateral slip, creep taken off, reaching 0.05 m/s) against the
friction-limited ideal robot's, and the longitudinal onset under a 6 m/s^3 demand ramp
(mu 0.3 and 0.5) against the load-transfer limit mu g / (1 + mu h / L), with the peak
acceleration over mu g; each with the tyre's saturation slip 0 (off) and 0.1 m/s.

    python experiments/slip_onset.py [--smoke]

Units: s, m/s^2 (as multiples of mu g). ``--smoke``: the longitudinal ramp at mu 0.3 only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the tests' helpers
import test_slip_onset as T  # noqa: E402


def longitudinal(mu: float, s_sat: float) -> dict:
    t, demand, fwd, rim, geo = T._ramp(mu, s_sat=s_sat)
    dt = float(t[1] - t[0])
    a_max = mu * T.G / (1.0 + mu * geo["com_height_m"] / geo["caster_arm_m"])
    accel = np.convolve(np.gradient(fwd, dt), np.ones(10) / 10, mode="same")
    s = np.cumsum(np.maximum(0.0, demand - a_max)) * dt
    creep = T.CREEP_TIME_S * np.minimum(demand, a_max)
    return {
        "onset_s": T._crossing(t, rim - fwd - creep, T.EPS),
        "predicted_s": T._crossing(t, s, T.EPS),
        "peak_mu_g": float(accel[20:-20].max() / (mu * T.G)),
    }


def lateral(mu: float, t_final: float, s_sat: float) -> dict:
    t, dt, demand, s, lat = T._runs(mu, t_final, s_sat)
    sliding = lat - T.CREEP_TIME_S * np.minimum(demand, mu * T.G)
    return {"onset_s": T._crossing(t, sliding, T.EPS), "predicted_s": T._crossing(t, s, T.EPS)}


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="the longitudinal ramp at mu 0.3")
    args = ap.parse_args(argv)
    out = []
    for s_sat in (0.0, 0.1):
        for mu in (0.3,) if args.smoke else (0.3, 0.5):
            r = longitudinal(mu, s_sat)
            print(
                f"tyre {s_sat:g} m/s, longitudinal mu {mu:g}: onset {r['onset_s']:.3f} s, "
                f"predicted {r['predicted_s']:.3f} s, peak {r['peak_mu_g']:.3f} mu g"
            )
            out.append({"tyre": s_sat, "kind": "longitudinal", "mu": mu, **r})
        if args.smoke:
            continue
        for mu, t_final in ((0.12, 13.5), (0.2, 16.5)):
            r = lateral(mu, t_final, s_sat)
            print(f"tyre {s_sat:g} m/s, lateral mu {mu:g}: onset {r['onset_s']:.3f} s, "
                  f"predicted {r['predicted_s']:.3f} s")  # fmt: skip
            out.append({"tyre": s_sat, "kind": "lateral", "mu": mu, **r})
    return out


if __name__ == "__main__":
    main()
