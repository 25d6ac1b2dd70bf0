"""`log metrics`: the run's metrics recomputed from its MCAP equal dof_metrics on the arrays written."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest
from fixtures_log import run_log, topic

from drivers import logread
from drivers.cli import main
from hil.errors import LogError
from hil.log_metrics import DOFS, LogWarning, metrics_from_log
from hil.metrics import dof_metrics


def _expected(run) -> dict:
    out = {}
    for d in DOFS:
        x = run.true_pos[d] if run.position_kind[d] == "position" else run.true_pos[d] - run.true_pos[d][0]
        out[d] = dof_metrics(
            run.t,
            run.x_d[d],
            run.v_d[d],
            x,
            run.true_vel[d],
            run.setpoints,
            run.thrust_max_N,
            d,
            run.window_s,
            angular_position=(d == "yaw" and run.position_kind[d] == "position"),
            x_meas=run.measured_pos[d],
        )
    return out


def test_metrics_from_log_equal_dof_metrics_on_written_arrays(tmp_path: Path) -> None:
    run = run_log(tmp_path, 40.0)
    assert {c.topic for c in logread.info(run.path).channels} >= {topic(k) for k in ("control", "truth", "thrusters")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)  # logs without TruthState.surge_distance_m warn (integral of u)
        got = metrics_from_log(run.path)
    exp = _expected(run)
    assert set(got["dofs"]) == set(DOFS)
    for d in DOFS:
        assert set(got["dofs"][d]) == set(exp[d])
        for k, v in exp[d].items():
            assert got["dofs"][d][k] == pytest.approx(v, rel=1e-9, abs=1e-12), (d, k)
    assert any(got["dofs"][d]["saturated_fraction"] > 0 for d in DOFS)  # the fixture saturates sometimes
    md = run.metadata["run"]
    assert got["scenario"] == md["scenario"] and got["controller"] == md["controller"]
    assert got["transport"] == md["transport"] and got["seed"] == int(md["seed"]) and got["plant"] == md["plant"]
    assert got["controllers"] == {"surge": "pi", "heave": "pi", "yaw": "afsm"}
    assert got["sim_s"] == pytest.approx(len(run.t) * 0.1)
    assert got["wall_s"] == pytest.approx(float(md["wall_s"]))


def test_measured_metrics_use_the_control_channel(tmp_path: Path) -> None:
    run = run_log(tmp_path, 20.0, omit=("truth",))
    got = metrics_from_log(run.path, measured=True)
    assert got["dofs"]["yaw"]["position_error"] == pytest.approx(_expected(run)["yaw"]["position_error"], abs=0.01)


def test_missing_truth_is_named(tmp_path: Path) -> None:
    run = run_log(tmp_path, 5.0, omit=("truth",))
    with pytest.raises(LogError, match=r"snorkel\.TruthState \(snorkel/<vehicle-id>/truth\).*channels present"):
        metrics_from_log(run.path)


def test_missing_run_metadata_keys_are_named(tmp_path: Path) -> None:
    from drivers.recorder import Recorder

    src = run_log(tmp_path, 5.0)
    dst = tmp_path / "nometa.mcap"
    with Recorder(dst, {"run": {"scenario": "x"}}) as rec:
        for m in logread.iter_messages(src.path):
            rec.write(m.topic, _static(m), m.log_time_ns, m.publish_time_ns)
    with pytest.raises(LogError, match="metadata run lacks controller, transport, adaptation_window_s"):
        metrics_from_log(dst)


def _static(m):
    """Decoded (dynamic) message -> our generated class, so Recorder registers the real schema."""
    from drivers import proto

    cls = getattr(proto, m.schema_name.split(".")[-1])
    return cls.FromString(m.message.SerializeToString())


def test_truth_gap_is_reported(tmp_path: Path) -> None:
    from drivers.recorder import Recorder

    src = run_log(tmp_path, 5.0)
    dst = tmp_path / "gap.mcap"
    with Recorder(dst, logread.info(src.path).metadata) as rec:
        for m in logread.iter_messages(src.path):
            if m.topic == topic("truth") and 2.0 < m.message.sim_time_s < 2.25:
                continue
            rec.write(m.topic, _static(m), m.log_time_ns, m.publish_time_ns)
    with pytest.raises(LogError, match=r"TruthState is missing at 2 of 50 control instants \(first at t=2\.100 s\)"):
        metrics_from_log(dst)


def test_cli_log_metrics_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = run_log(tmp_path, 10.0)
    assert main(["log", "metrics", run.path, "--json"]) == 0
    out, err = capsys.readouterr()
    got = json.loads(out)
    exp = _expected(run)
    assert got["dofs"]["yaw"]["position_error"] == pytest.approx(exp["yaw"]["position_error"], rel=1e-9)
    assert "warning" not in err  # TruthState.surge_distance_m is recorded: nothing approximated
    assert main(["log", "metrics", run.path]) == 0
    assert "position_error" in capsys.readouterr().out
    assert main(["log", "metrics", str(tmp_path / "nope.mcap")]) == 1
    assert "no such file" in capsys.readouterr().err


def _strict_json(text: str):
    def refuse(name: str):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_a_log_that_ends_within_its_adaptation_window_has_no_norms_and_says_why(tmp_path, capsys) -> None:
    """An operator who quits the bench before the window ends (the norms are taken after it): the
    metrics say so, with no NaN table, no numpy warnings and JSON that a strict parser reads."""
    from drivers.recorder import Recorder

    src = run_log(tmp_path, 5.0)
    meta = logread.info(src.path).metadata
    dst = tmp_path / "short.mcap"
    with Recorder(dst, {**meta, "run": {**meta["run"], "adaptation_window_s": "40.0"}}) as rec:
        for m in logread.iter_messages(src.path):
            rec.write(m.topic, _static(m), m.log_time_ns, m.publish_time_ns)
    got = metrics_from_log(dst)
    assert got["dofs"] == {}
    assert "4.9 s" in got["no_metrics"] and "40 s adaptation window" in got["no_metrics"]
    assert main(["log", "metrics", str(dst), "--json"]) == 0
    out, err = capsys.readouterr()
    assert _strict_json(out)["no_metrics"] == got["no_metrics"] and "warning" not in err
    assert main(["log", "metrics", str(dst)]) == 0
    out, err = capsys.readouterr()
    assert f"no error norms: {got['no_metrics']}" in out and "nan" not in out and "warning" not in err
