# SPDX-License-Identifier: Apache-2.0
"""Tracking metrics of a run, the columns of the study table (names kept stable)."""
from __future__ import annotations

import numpy as np

LAST_WINDOW = 1.0   # s: the "last second" of a run, where the transient is over


def last_window(t) -> np.ndarray:
    """Return the mask of the samples of ``t`` (K,) in the run's last second.

    Half a sample of slack keeps the sample at exactly t[-1] - LAST_WINDOW out, so the window
    holds LAST_WINDOW / T samples whatever the rounding of t. T is the median interval: a
    wall-clock recording can open with a gap, and half of one over 2 s emptied the window.
    """
    t = np.asarray(t, dtype=float)
    return t >= t[-1] - LAST_WINDOW + 0.5 * (float(np.median(np.diff(t))) if t.size > 1 else 0.0)


def last_second_rms(t, e):
    """Return the RMS of e over the run's last second of ``t`` (K,).

    e (K,), one axis's, gives a float, summed in one order wherever e comes from: a column of
    the core's (K, N) run reduced along its axis came out an ulp off the same values from a
    bag. e (K, N) gives each column's, an array (N,).
    """
    e = np.asarray(e, dtype=float)
    if e.ndim == 1:
        return float(np.sqrt(np.mean(np.ascontiguousarray(e)[last_window(t)] ** 2)))
    return np.sqrt(np.mean(e[last_window(t)] ** 2, axis=0))


def tracking_metrics(t, e, u, theta, diverged=False) -> dict:
    """Measure how one axis tracked.

    The figures are rms_e, max_abs_e, rms_e_last1s, max_abs_e_last1s, max_abs_u, rms_u (the
    control effort), theta_final and diverged, from t (K,), e (K,), u (K,) and theta (K, n).
    Non-finite samples count as divergence.
    """
    t, e, u, theta = (np.asarray(a, dtype=float) for a in (t, e, u, theta))
    if t.size == 0:
        raise ValueError("no samples to compute metrics from")
    last = last_window(t)
    finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(u)))
    return {
        "rms_e": float(np.sqrt(np.mean(e ** 2))),
        "max_abs_e": float(np.max(np.abs(e))),
        "rms_e_last1s": float(np.sqrt(np.mean(e[last] ** 2))),
        "max_abs_e_last1s": float(np.max(np.abs(e[last]))),
        "max_abs_u": float(np.max(np.abs(u))),
        "rms_u": float(np.sqrt(np.mean(u ** 2))),
        "theta_final": [float(x) for x in theta[-1]] if theta.size else [],
        "diverged": bool(diverged) or not finite,
    }


def run_metrics(run, b: int = 0) -> dict:
    """Metrics of entry b of a core ``Run``."""
    return tracking_metrics(run.t, run.e[:, b], run.u[:, b], run.theta[:, b], run.diverged[b])
