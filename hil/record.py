"""Per-control-step record of a run: truth columns (world side) and control columns (vehicle
side), kept apart so each process of a bus run writes its own half and the parent joins them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.autopilot import ControlStep
from hil.config import DOFS, Scenario
from hil.metrics import dof_metrics, no_norms

# column names, in the order add_truth / add_control append their values
TRUTH_KEYS = (
    "t",
    *(f"{d}.x" for d in DOFS),
    "surge.v",
    "heave.v",
    "yaw.v",
    *(k for i in range(4) for k in (f"thrust{i}.true", f"omega{i}")),
)
CONTROL_KEYS = (
    "t",
    *(f"{d}.{k}" for d in DOFS for k in ("x_d", "v_d", "x_meas", "v_meas", "tau", "s", "f_hat", "g_hat")),
    *(f"setpoint{i}" for i in range(4)),
)


class _Half:
    """One half of a record (truth or control): columns in the order of ``keys``, created with the
    first row; rows added since the columns were last read are kept as tuples and appended to them
    in one go when they are read (a row a control step, ~30 values: appending each to its column
    at every step cost more than the step's record itself)."""

    def __init__(self, keys: tuple[str, ...], cols: dict[str, list[float]] | None = None) -> None:
        self.keys = keys
        self.cols: dict[str, list[float]] = {} if cols is None else cols
        self.rows: list[tuple[float, ...]] = []

    def columns(self) -> dict[str, list[float]]:
        if self.rows:
            rows, self.rows = self.rows, []
            for k, values in zip(self.keys, zip(*rows)):
                self.cols.setdefault(k, []).extend(values)
        return self.cols


@dataclass
class RunRecord:
    scenario: Scenario
    thrust_max_N: float
    position_kind: dict[str, str]  # dof -> "position" | "velocity" reference
    _origin: dict[str, float] = field(default_factory=dict)
    _truth: _Half = field(default_factory=lambda: _Half(TRUTH_KEYS))
    _control: _Half = field(default_factory=lambda: _Half(CONTROL_KEYS))

    @property
    def truth_cols(self) -> dict[str, list[float]]:
        """World side, one list per TRUTH_KEYS column (what add_truth added, or load_half read)."""
        return self._truth.columns()

    @truth_cols.setter
    def truth_cols(self, cols: dict[str, list[float]]) -> None:
        self._truth = _Half(TRUTH_KEYS, cols)

    @property
    def control_cols(self) -> dict[str, list[float]]:
        """Vehicle side, one list per CONTROL_KEYS column."""
        return self._control.columns()

    @control_cols.setter
    def control_cols(self, cols: dict[str, list[float]]) -> None:
        self._control = _Half(CONTROL_KEYS, cols)

    def add_truth(self, truth) -> None:
        """World side: the true state at a control instant (a hil.world.TruthSample)."""
        st = truth.state
        pos = (truth.surge_distance_m, st.depth, st.psi)  # in DOFS order
        if not self._origin:
            self._origin = dict(zip(DOFS, pos))
        row = [truth.t_s]
        for d, x in zip(DOFS, pos):
            row.append(x if self.position_kind[d] == "position" else x - self._origin[d])
        row += (st.u, st.w, st.r)
        for i in range(4):
            row += (truth.thrust_N[i], st.omega[i])
        self._truth.rows.append(tuple(row))

    def add_control(self, cs: ControlStep) -> None:
        """Vehicle side: what the controller decided at a control instant."""
        row = [cs.t_s]
        for d in DOFS:
            ref, out = cs.refs[d], cs.outputs[d]
            row += (ref.x_d, ref.v_d, cs.positions[d], cs.velocities[d], cs.tau_si[d], out.s, out.f_hat, out.g_hat)
        row += cs.setpoints_N[:4]
        self._control.rows.append(tuple(row))

    def add(self, truth, cs: ControlStep) -> None:
        self.add_truth(truth)
        self.add_control(cs)

    # -- persistence for bus runs ---------------------------------------------------------
    @staticmethod
    def save_cols(path: str | Path, cols: dict[str, list[float]]) -> None:
        np.savez(path, **{k: np.asarray(v, dtype=np.float64) for k, v in cols.items()})

    def load_half(self, path: str | Path, side: str) -> None:
        with np.load(path) as z:
            cols = {k: z[k].tolist() for k in z.files}
        if side == "truth":
            self.truth_cols = cols
        else:
            self.control_cols = cols

    # -- analysis -------------------------------------------------------------------------
    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
        n = min(len(self.truth_cols.get("t", [])), len(self.control_cols.get("t", [])))
        cols = {k: np.asarray(v[:n]) for k, v in {**self.truth_cols, **self.control_cols}.items()}
        sp = np.stack([cols[f"setpoint{i}"] for i in range(4)], axis=1) if n else np.zeros((0, 4))
        return cols["t"], cols, sp

    def no_norms(self) -> str | None:
        """Why this record has no error norms (it ended within the adaptation window), or None."""
        return no_norms(self.arrays()[0], self.scenario.adaptation_window_s)

    def metrics(self, measured: bool = False) -> dict[str, dict[str, float]]:
        """Each DOF's error norms after the adaptation window; {} for a record that ended within
        it (no_norms() says so)."""
        t, c, sp = self.arrays()
        if no_norms(t, self.scenario.adaptation_window_s) is not None:
            return {}
        out = {}
        for d in DOFS:
            xs, vs = (f"{d}.x_meas", f"{d}.v_meas") if measured else (f"{d}.x", f"{d}.v")
            out[d] = dof_metrics(
                t,
                c[f"{d}.x_d"],
                c[f"{d}.v_d"],
                c[xs],
                c[vs],
                sp,
                self.thrust_max_N,
                d,
                self.scenario.adaptation_window_s,
                angular_position=(d == "yaw" and self.position_kind[d] == "position"),
                x_meas=c[f"{d}.x_meas"],
            )
        return out
