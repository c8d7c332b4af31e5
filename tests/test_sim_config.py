"""SimConfig: the packaged sim.yaml is a ROS 2 parameters file holding exactly the defaults; bad values are named."""

from __future__ import annotations

import math

import pytest
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

from catchwater_sim.config import MM_PER_H_IN_M_PER_S, SimConfig, SimConfigError, default_file


def test_the_packaged_file_holds_the_defaults_and_ros_reads_it():
    assert SimConfig.load(default_file()) == SimConfig()
    ros = parameter_dict_from_yaml_file(str(default_file()), target_nodes=["sim"])
    values = {name: parameter_value_to_python(p.value) for name, p in ros.items()}
    assert SimConfig.from_parameters(values) == SimConfig()
    assert values == SimConfig().to_parameters()


def test_derived_values():
    rate_m_s = 3600.0 * MM_PER_H_IN_M_PER_S
    assert rate_m_s == pytest.approx(1e-3)  # 3 600 mm/h is 1 mm/s
    assert SimConfig(frame_rate_hz=25.0).frame_period_s == pytest.approx(0.04)
    assert SimConfig(frame_rate_hz=25.0, speed=4.0).wall_period_s == pytest.approx(0.01)


def test_sph_overrides_flat_or_nested():
    flat = SimConfig.from_parameters({"sph.spacing": 0.04, "seed": 5})
    nested = SimConfig.from_parameters({"sph": {"spacing": 0.04}, "seed": 5})
    assert flat == nested
    assert flat.sph_params().spacing == 0.04 and flat.sph_params().stiffness == 100.0
    assert SimConfig.from_parameters(flat.to_parameters()) == flat


def test_a_file_without_a_sim_section_gives_the_defaults(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("game:\n  ros__parameters:\n    turn_timeout_s: 5.0\n")
    assert SimConfig.load(path) == SimConfig()


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"rain_intensity_mm_h": -1.0}, "rain_intensity_mm_h"),
        ({"rain_intensity_mm_h": math.nan}, "rain_intensity_mm_h"),
        ({"frame_rate_hz": 0.0}, "frame_rate_hz"),
        ({"speed": 0.0}, "speed"),
        ({"speed": 200.0}, "speed"),
        ({"speed": math.inf}, "speed"),
        ({"particle_budget": 0}, "particle_budget"),
        ({"particle_budget": 100.0}, "particle_budget"),
        ({"particle_budget": True}, "particle_budget"),
        ({"transducer_tau_s": -0.1}, "transducer_tau_s"),
        ({"pipe_capacity_m3_s": 0.0}, "pipe_capacity_m3_s"),
        ({"pipe_bore_m": 0.0}, "pipe_bore_m"),
        ({"pipe_bore_m": 2.0}, "pipe_bore_m"),
        ({"seed": -1}, "seed"),
        ({"rain": 5.0}, "unknown simulation parameter 'rain'"),
        ({"sph.smoothing": 0.1}, "smoothing"),
        ({"sph.spacing": 5.0}, "spacing"),
    ],
)
def test_bad_values_are_refused_by_name(values, match):
    with pytest.raises(SimConfigError, match=match):
        SimConfig.from_parameters(values)
