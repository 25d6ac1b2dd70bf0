"""The paper's error norms (Section 5) from a run's record, after the adaptation window.

    position_error = mean |x_d - x|,  velocity_error = mean |v_d - v|     (plus RMS of each)
    effort = mean |thrust setpoint after limits| of one thruster of the DOF (N)
    saturated_fraction = fraction of control periods with a thruster of the DOF at its limit
By default x, v are the plant's true state; with measured=True the vehicle's sensor signals.
    position_error_measured = mean |x_d - x_meas| against the position the vehicle measured
(given x_meas): in 5.1 the Euler integral of the gyro rate, the paper's 5.1 measure (Section 5.1:
"the integration of the measured velocity" against "the integration of the velocity reference").
Pure: arrays in, numbers out.
"""

from __future__ import annotations

import numpy as np

from hil.thrusters import DOF_THRUSTERS


def no_norms(t_s: np.ndarray, window_s: float) -> str | None:
    """Why a run has no error norms (None: it has them): none of its control periods (t_s, s) lies
    at or after the adaptation window's end, which the norms are taken after (an operator who
    quits the bench within the window's first window_s seconds)."""
    if len(t_s) and t_s[-1] >= window_s - 1e-9:
        return None
    ran = f"its last control period at {t_s[-1]:.1f} s" if len(t_s) else "no control period"
    return (
        f"the run ended ({ran}) before its {window_s:g} s adaptation window did: "
        "the error norms are taken after the window (Section 5)"
    )


def dof_metrics(
    t_s: np.ndarray,
    x_d: np.ndarray,
    v_d: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    setpoints_N: np.ndarray,
    thrust_max_N: float,
    dof: str,
    window_s: float,
    angular_position: bool = False,
    x_meas: np.ndarray | None = None,
) -> dict[str, float]:
    """Metrics of one DOF. setpoints_N: (n, 4) limited setpoints; arrays sampled per control period.
    ValueError when no period lies after the window (no_norms says why)."""
    reason = no_norms(t_s, window_s)
    if reason is not None:
        raise ValueError(f"no error norms: {reason}")
    m = t_s >= window_s - 1e-9
    ep = x_d[m] - x[m]
    if angular_position:
        ep = (ep + np.pi) % (2 * np.pi) - np.pi
    ev = v_d[m] - v[m]
    epm = None if x_meas is None else x_d[m] - x_meas[m]
    if epm is not None and angular_position:
        epm = (epm + np.pi) % (2 * np.pi) - np.pi
    i0, i1 = DOF_THRUSTERS[dof]
    sp = setpoints_N[m]
    sat = (np.abs(sp[:, i0]) >= thrust_max_N - 1e-6) | (np.abs(sp[:, i1]) >= thrust_max_N - 1e-6)
    out = {
        "position_error": float(np.mean(np.abs(ep))),
        "velocity_error": float(np.mean(np.abs(ev))),
        "effort": float(np.mean(np.abs(sp[:, i0]))),
        "saturated_fraction": float(np.mean(sat)),
        "position_error_rms": float(np.sqrt(np.mean(ep**2))),
        "velocity_error_rms": float(np.sqrt(np.mean(ev**2))),
    }
    if epm is not None:
        out["position_error_measured"] = float(np.mean(np.abs(epm)))
    return out
