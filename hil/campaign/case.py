"""One case, run where the task lands (a Dask worker, or this process): the function every
campaign, `paper` and the robustness study submit, one call per run.

- inproc: hil.runner.run_inproc in the worker itself; the timeout is checked at every control
  period (the run raises CaseTimeout past it).
- lockstep: `snorkel-hil run --transport lockstep --bus udp --json` as a child process, which puts
  itself into a private network namespace with its own bus port, as `run` does (needs root). Dask
  workers are daemonic and cannot own process pools; a plain child process is fine.

A run that raises or times out returns a row with `error` set: a failed case, never a lost one.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from hil.campaign.spec import Case
from hil.errors import SnorkelError


class CaseTimeout(SnorkelError):
    """A case ran longer than the campaign's timeout_s."""


@functools.lru_cache(maxsize=256)
def _duration_s(scenario_ref: str) -> float:
    from hil.config import load_scenario

    return load_scenario(scenario_ref).duration_s


def case_timeout_s(case: Case) -> float:
    """The case's own timeout_s (set from the campaign file), else TIMEOUT_BASE_S + its scenario's
    duration_s (docs/campaigns.md)."""
    from hil.campaign.spec import TIMEOUT_BASE_S

    return case.timeout_s if case.timeout_s is not None else TIMEOUT_BASE_S + _duration_s(case.scenario_ref)


def _profile_file(case: Case, directory: str | None) -> str:
    """The plant reference for this case: a name/path, or a sampled profile written as TOML."""
    if case.profile is None:
        return case.plant_ref
    from hil.config import TruthProfile
    from hil.robustness import write_profile

    return str(write_profile(TruthProfile.model_validate(case.profile), directory))


def flatten(result: dict) -> dict:
    """The metrics of `run --json` as flat columns: yaw.position_error, ..., sim_s, bus_frames."""
    out = {f"{dof}.{k}": v for dof, ms in result["dofs"].items() for k, v in ms.items()}
    out["sim_s"] = result["sim_s"]
    out["run_wall_s"] = result["wall_s"]
    if "bus_frames" in result:
        out["bus_frames"] = result["bus_frames"]
    return out


def _inproc(case: Case, timeout_s: float, log_path: str | None) -> dict:
    from hil.runner import Bench, result_json, run_inproc

    # a folder only for a sampled profile's TOML: a run of a named plant writes nothing, so a
    # worker ended mid-run (a hung run's restart) leaves nothing behind
    sampled = case.profile is not None
    folder = tempfile.TemporaryDirectory(prefix="snorkel-case-") if sampled else contextlib.nullcontext()
    with folder as d:
        plant = _profile_file(case, d)
        bench = Bench.load(case.scenario_ref, None, plant, case.seed)
        bench.controllers = case.controllers(bench.scenario.test_dof)
        deadline = time.monotonic() + timeout_s

        def on_step(k, world, cs):
            if k % 50 == 0 and time.monotonic() > deadline:
                raise CaseTimeout(f"case ran longer than timeout_s = {timeout_s:g} s (at step {k} of {bench.n_steps})")

        if log_path is None:
            record, info = run_inproc(bench, on_step=on_step)
            if case.series:  # the figures of `paper --plots`, from this very run
                from hil.plots import series_of

                return {**result_json(bench, record, info), "series": series_of(bench, record)}
        else:
            from hil.run_log import InprocLog

            log = InprocLog(bench, log_path)
            info = None
            try:
                record, info = run_inproc(bench, on_step=on_step, on_output=log.on_output, on_frame=log.on_frame)
            finally:
                log.close(info)
        return result_json(bench, record, info)


def _lockstep(case: Case, timeout_s: float, log_path: str | None) -> dict:
    from hil.transport.bus_run import snorkel_command

    with tempfile.TemporaryDirectory(prefix="snorkel-case-") as d:
        plant = _profile_file(case, d)
        # always the udp bus, each run in a namespace of its own: parallel runs on one shared vcan0
        # would read each other's frames
        argv = snorkel_command() + [
            "run",
            case.scenario_ref,
            "--transport",
            "lockstep",
            "--bus",
            "udp",
            "--json",
            "--plant",
            plant,
        ]
        # the same controllers as inproc: a bare name on the test DOF only
        from hil.config import load_scenario

        ctl = case.controllers(load_scenario(case.scenario_ref).test_dof)
        argv += ["--controller", ",".join(f"{k}={v}" for k, v in ctl.items())]
        if case.seed is not None:
            argv += ["--seed", str(case.seed)]
        if log_path is not None:
            argv += ["--log", log_path]
        try:
            p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, start_new_session=True)
        except subprocess.TimeoutExpired as err:
            raise CaseTimeout(f"lockstep run ran longer than timeout_s = {timeout_s:g} s") from err
        if p.returncode != 0:
            last = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
            raise SnorkelError(f"`snorkel-hil run --transport lockstep` exited {p.returncode}: {last}")
        return json.loads(p.stdout)


def run_case(case: Case, log_path: str | None = None, code: dict | None = None) -> dict:
    """Run one case; the results row: case keys, every metric of `run --json`, wall_s, worker, error.
    `code`: the campaign's code identity; a worker running other code fails the case, named."""
    t0 = time.perf_counter()
    row: dict = {
        "case_id": case.case_id,
        "scenario": case.scenario,
        "controller": case.controller,
        "plant": case.plant,
        "seed": case.seed,
        "transport": case.transport,
    }
    row.update({f"dev.{k}": v for k, v in case.deviations})
    try:
        if code is not None:
            from hil.campaign.cluster import check_same_code

            check_same_code(code)
        res = (_inproc if case.transport == "inproc" else _lockstep)(case, case_timeout_s(case), log_path)
        row.update(flatten(res))
        row["run_seed"] = res["seed"]
        if "series" in res:
            row["series"] = res["series"]
        row["error"] = None
    except Exception as err:  # noqa: BLE001 -- the task's edge: a failed case, never a lost one
        row["error"] = f"{type(err).__name__}: {err}"
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def run_case_logged(case: Case, code: dict | None = None) -> tuple[dict, bytes | None]:
    """Run a (failing) case again with its MCAP log; the log's bytes travel back to the client, so
    a worker on another host needs no shared folder."""
    with tempfile.TemporaryDirectory(prefix="snorkel-case-log-") as d:
        path = Path(d) / "run.mcap"
        row = run_case(case, str(path), code)
        return row, (path.read_bytes() if path.exists() else None)
