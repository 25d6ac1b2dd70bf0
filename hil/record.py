"""Per-control-step record of a run (truth + what the vehicle decided), and metrics from it."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hil.autopilot import ControlStep
from hil.config import DOFS, Scenario
from hil.metrics import dof_metrics
from hil.world import TruthSample


@dataclass
class RunRecord:
    scenario: Scenario
    thrust_max_N: float
    position_kind: dict[str, str]          # dof -> "position" | "velocity" reference
    t: list[float] = field(default_factory=list)
    cols: dict[str, list[float]] = field(default_factory=dict)
    setpoints: list[tuple[float, ...]] = field(default_factory=list)
    _origin: dict[str, float] = field(default_factory=dict)

    def _put(self, key: str, v: float) -> None:
        self.cols.setdefault(key, []).append(v)

    def add(self, truth: TruthSample, cs: ControlStep) -> None:
        st = truth.state
        if not self._origin:
            self._origin = {"surge": truth.surge_distance_m, "heave": st.depth, "yaw": st.psi}
        true_pos = {"surge": truth.surge_distance_m, "heave": st.depth, "yaw": st.psi}
        true_vel = {"surge": st.u, "heave": st.w, "yaw": st.r}
        self.t.append(cs.t_s)
        for d in DOFS:
            ref = cs.refs[d]
            pos = true_pos[d] if self.position_kind[d] == "position" else true_pos[d] - self._origin[d]
            self._put(f"{d}.x_d", ref.x_d)
            self._put(f"{d}.v_d", ref.v_d)
            self._put(f"{d}.x", pos)
            self._put(f"{d}.v", true_vel[d])
            self._put(f"{d}.x_meas", cs.positions[d])
            self._put(f"{d}.v_meas", cs.velocities[d])
            out = cs.outputs[d]
            self._put(f"{d}.tau", cs.tau_si[d])
            self._put(f"{d}.s", out.s)
            self._put(f"{d}.f_hat", out.f_hat)
            self._put(f"{d}.g_hat", out.g_hat)
        self.setpoints.append(cs.setpoints_N)
        for i, th in enumerate(truth.thrust_N):
            self._put(f"thrust{i}.true", th)
            self._put(f"omega{i}", st.omega[i])

    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
        return np.asarray(self.t), {k: np.asarray(v) for k, v in self.cols.items()}, np.asarray(self.setpoints)

    def metrics(self, measured: bool = False) -> dict[str, dict[str, float]]:
        t, c, sp = self.arrays()
        out = {}
        for d in DOFS:
            xs, vs = (f"{d}.x_meas", f"{d}.v_meas") if measured else (f"{d}.x", f"{d}.v")
            out[d] = dof_metrics(t, c[f"{d}.x_d"], c[f"{d}.v_d"], c[xs], c[vs], sp, self.thrust_max_N, d,
                                 self.scenario.adaptation_window_s,
                                 angular_position=(d == "yaw" and self.position_kind[d] == "position"))
        return out
