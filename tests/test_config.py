"""Config loading: a bad file raises ConfigError naming the file and the key (configs are typed,
frozen objects validated once at load, so nothing downstream meets a bad value)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from hil import config as C
from hil.errors import ConfigError


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _controllers_with(tmp_path: Path, old: str, new: str) -> Path:
    text = (C.CONFIG_DIR / "controllers.toml").read_text()
    assert old in text
    return _write(tmp_path, "controllers.toml", text.replace(old, new, 1))


def test_shipped_configs_load():
    C.load_vehicle(), C.load_thrusters(), C.load_sensors(), C.load_controllers()
    for name in ("tank", "nominal"):
        C.load_plant(name)
    for name in C.scenario_names():
        assert C.load_scenario(name).name == name


def test_invalid_toml_names_the_file(tmp_path):
    p = _write(tmp_path, "broken.toml", 'name = "tank"\ndrag_scale = [1.0,\n')
    with pytest.raises(ConfigError, match=re.escape(str(p))) as ei:
        C.load_plant(str(p))
    assert "not valid TOML" in str(ei.value)
    assert isinstance(ei.value.__cause__, tomllib.TOMLDecodeError)


def test_missing_file_names_the_file(tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=re.escape(str(p))):
        C.load_plant(str(p))


def test_unknown_plant_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"no plant named 'tnak'.*tank"):
        C.load_plant("tnak")


@pytest.mark.parametrize(
    "line,key,found",
    [
        ("tether_drag_N_per_m_s = -1.0", "tether_drag_N_per_m_s", "-1.0"),
        ("thrust_coefficient_scale = 3.0", "thrust_coefficient_scale", "3.0"),
        ("advance_speed_loss = 1.5", "advance_speed_loss", "1.5"),
        ("net_buoyancy_N = 90.0", "net_buoyancy_N", "90.0"),
        ("drag_scale = { surge = 0.0 }", "drag_scale.surge", "0.0"),
        ("added_mass_scale = 11", "added_mass_scale.surge", "11"),
    ],
)
def test_out_of_range_truth_values_name_file_key_and_value(tmp_path, line, key, found):
    p = _write(tmp_path, "bad-plant.toml", f'name = "bad"\n{line}\n')
    with pytest.raises(ConfigError) as ei:
        C.load_plant(str(p))
    msg = str(ei.value)
    assert str(p) in msg and f"'{key}'" in msg and found in msg, msg


def test_unknown_key_is_refused_by_name(tmp_path):
    p = _write(tmp_path, "typo.toml", 'name = "typo"\ndrag_scal = 1.2\n')
    with pytest.raises(ConfigError, match=r"typo\.toml: key 'drag_scal'"):
        C.load_plant(str(p))


def test_bad_controller_gain_names_the_table_and_dof(tmp_path):
    p = _controllers_with(tmp_path, "yaw = { Kp = 13.68, Ki = 3.13 }", "yaw = { Kp = -13.68, Ki = 3.13 }")
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r": key 'pi\.yaw\.Kp'.*-13\.68"):
        C.load_controllers(p)


def test_control_period_out_of_range(tmp_path):
    p = _controllers_with(tmp_path, "control_period_s = 0.1", "control_period_s = 2.0")
    with pytest.raises(ConfigError, match=r"key 'control_period_s'.*2\.0"):
        C.load_controllers(p)


def test_rule_naming_an_unknown_membership_set(tmp_path):
    p = _controllers_with(tmp_path, 'heave_g = ["heave3"]', 'heave_g = ["heave7"]')
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r".*heave_g.*heave7"):
        C.load_controllers(p)


def test_eps_above_theta_g0_is_refused(tmp_path):
    p = _controllers_with(tmp_path, "eps = 0.0022", "eps = 0.01")
    with pytest.raises(ConfigError, match=r"adaptation\.heave.*eps"):
        C.load_controllers(p)


def test_thrusters_in_the_wrong_order_are_refused(tmp_path):
    text = (C.CONFIG_DIR / "thrusters.toml").read_text().replace('name = "port"', 'name = "left"', 1)
    p = _write(tmp_path, "thrusters.toml", text)
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r".*'left'"):
        C.load_thrusters(p)


def test_a_depth_reference_band_beyond_the_tank_floor_is_refused(tmp_path):
    text = (
        (C.CONFIG_DIR / "vehicle.toml")
        .read_text()
        .replace("reference_depth_max_m = 1.75", "reference_depth_max_m = 2.5")
    )
    p = _write(tmp_path, "vehicle.toml", text)
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r".*tank.*reference_depth_max_m <= depth_m"):
        C.load_vehicle(p)


def test_the_plant_walls_and_the_operator_depth_band_come_from_the_tank_config():
    from hil import operator
    from hil.plant import PlantParams

    vehicle = C.load_vehicle()
    wide = vehicle.model_copy(update={"tank": vehicle.tank.model_copy(update={"radius_m": 3.0, "depth_m": 5.0})})
    p = PlantParams.build(wide, C.load_plant("tank"), C.load_thrusters())
    assert p.centre_radius_max_m == pytest.approx(3.0 - vehicle.rigid_body.length_m / 2)
    assert p.depth_max_m == pytest.approx(5.0 - vehicle.rigid_body.height_m / 2)
    tank = vehicle.tank
    assert (operator.DEPTH_MIN_M, operator.DEPTH_MAX_M) == (tank.reference_depth_min_m, tank.reference_depth_max_m)


def _scenario(tmp_path, ref: str, extra: str = "") -> Path:
    return _write(
        tmp_path, "sc.toml", f'name = "sc"\nduration_s = 10.0\ntest_dof = "yaw"\n{extra}\n[reference.yaw]\n{ref}\n'
    )


def test_scenario_reference_with_a_wrong_unit_names_key_and_units(tmp_path):
    p = _scenario(tmp_path, 'shape = "square"\namplitude_m_s = 1.0\nfrequency_hz = 0.1')
    with pytest.raises(ConfigError) as ei:
        C.load_scenario(str(p))
    msg = str(ei.value)
    assert str(p) in msg and "'reference'" in msg and "amplitude_m_s" in msg and "deg_s" in msg, msg


def test_scenario_window_not_shorter_than_duration(tmp_path):
    p = _scenario(
        tmp_path, 'shape = "square"\namplitude_deg_s = 10.0\nfrequency_hz = 0.1', extra="adaptation_window_s = 10.0"
    )
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r".*adaptation_window_s"):
        C.load_scenario(str(p))


def test_scenario_bad_shape_names_the_file_and_value(tmp_path):
    p = _scenario(tmp_path, 'shape = "sawtooth"\namplitude_deg_s = 10.0')
    with pytest.raises(ConfigError, match=re.escape(str(p)) + r": key 'reference.*sawtooth"):
        C.load_scenario(str(p))


def test_scenario_bad_shape_names_the_full_key(tmp_path):
    p = _scenario(tmp_path, 'shape = "sawtooth"\namplitude_deg_s = 10.0')
    with pytest.raises(ConfigError, match=r"key 'reference\.yaw\.shape'.*sawtooth"):
        C.load_scenario(str(p))


def test_units_in_a_scenario_are_converted_to_si(tmp_path):
    p = _scenario(tmp_path, 'shape = "square"\namplitude_deg_s = 10.0\noffset_deg_s = 2.0\nfrequency_hz = 0.1')
    ref = C.load_scenario(str(p)).reference["yaw"]
    assert ref.kind == "velocity"
    assert ref.amplitude == pytest.approx(0.17453292519943295, rel=1e-15)
    assert ref.offset == pytest.approx(0.03490658503988659, rel=1e-15)
