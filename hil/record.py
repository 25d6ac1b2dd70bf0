"""Per-control-step record of a run: truth columns (world side) and control columns (vehicle
side), kept apart so each process of a bus run writes its own half and the parent joins them."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.autopilot import ControlStep
from hil.config import DOFS, Scenario
from hil.metrics import dof_metrics


@dataclass
class RunRecord:
    scenario: Scenario
    thrust_max_N: float
    position_kind: dict[str, str]          # dof -> "position" | "velocity" reference
    truth_cols: dict[str, list[float]] = field(default_factory=dict)
    control_cols: dict[str, list[float]] = field(default_factory=dict)
    _origin: dict[str, float] = field(default_factory=dict)

    @staticmethod
    def _put(cols: dict[str, list[float]], key: str, v: float) -> None:
        cols.setdefault(key, []).append(v)

    def add_truth(self, truth) -> None:
        """World side: the true state at a control instant (a hil.world.TruthSample)."""
        st = truth.state
        pos = {"surge": truth.surge_distance_m, "heave": st.depth, "yaw": st.psi}
        if not self._origin:
            self._origin = dict(pos)
        c = self.truth_cols
        self._put(c, "t", truth.t_s)
        for d in DOFS:
            x = pos[d] if self.position_kind[d] == "position" else pos[d] - self._origin[d]
            self._put(c, f"{d}.x", x)
        self._put(c, "surge.v", st.u)
        self._put(c, "heave.v", st.w)
        self._put(c, "yaw.v", st.r)
        for i in range(4):
            self._put(c, f"thrust{i}.true", truth.thrust_N[i])
            self._put(c, f"omega{i}", st.omega[i])

    def add_control(self, cs: ControlStep) -> None:
        """Vehicle side: what the controller decided at a control instant."""
        c = self.control_cols
        self._put(c, "t", cs.t_s)
        for d in DOFS:
            ref, out = cs.refs[d], cs.outputs[d]
            self._put(c, f"{d}.x_d", ref.x_d)
            self._put(c, f"{d}.v_d", ref.v_d)
            self._put(c, f"{d}.x_meas", cs.positions[d])
            self._put(c, f"{d}.v_meas", cs.velocities[d])
            self._put(c, f"{d}.tau", cs.tau_si[d])
            self._put(c, f"{d}.s", out.s)
            self._put(c, f"{d}.f_hat", out.f_hat)
            self._put(c, f"{d}.g_hat", out.g_hat)
        for i in range(4):
            self._put(c, f"setpoint{i}", cs.setpoints_N[i])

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

    def metrics(self, measured: bool = False) -> dict[str, dict[str, float]]:
        t, c, sp = self.arrays()
        out = {}
        for d in DOFS:
            xs, vs = (f"{d}.x_meas", f"{d}.v_meas") if measured else (f"{d}.x", f"{d}.v")
            out[d] = dof_metrics(t, c[f"{d}.x_d"], c[f"{d}.v_d"], c[xs], c[vs], sp, self.thrust_max_N, d,
                                 self.scenario.adaptation_window_s,
                                 angular_position=(d == "yaw" and self.position_kind[d] == "position"),
                                 x_meas=c[f"{d}.x_meas"])
        return out
