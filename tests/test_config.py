"""The typed configuration: the paper's values as defaults, the TOML files, and errors naming the key."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from tmav_gym.config import ConfigError, SimConfig, from_dict, load_config, to_dict
from tmav_gym.physics import params as P

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

# Table 1 (octocopter) and Table 2 (tether) of the paper, and Section 4 (controller).
TABLE1 = {"mass": 2.132, "gravity": 9.796, "frame_area": 0.0185, "frame_drag_coefficient": 0.98}
INERTIA = (0.0628, 0.0762, 0.1014)
TABLE2 = {"diameter": 10e-3, "linear_density": 28e-3, "young_modulus": 2e9, "damping": 650.0,
          "drag_coefficient": 0.98, "length": 10.0}
SECTION4 = {"f_min": 2.0, "f_max": 40.0, "phi_max_deg": 30.0, "overshoot": 0.02, "peak_time": 2.0}


def test_defaults_are_table1():
    v = SimConfig().vehicle
    for key, value in TABLE1.items():
        assert getattr(v, key) == value, key
    assert tuple(v.inertia) == INERTIA


def test_defaults_are_table2():
    t = SimConfig().tether
    for key, value in TABLE2.items():
        assert getattr(t, key) == value, key
    assert t.n_nodes == 9  # Fig. 5
    assert t.axial_stiffness == pytest.approx(2e9 * math.pi * 0.005**2, rel=1e-12)


def test_defaults_are_section4():
    cfg = SimConfig()
    for key, value in SECTION4.items():
        assert getattr(cfg.controller, key) == value, key
    assert cfg.sim.sim_dt == 0.002  # T
    assert cfg.tethered is True
    assert cfg.attitude.mode == "geometric"
    assert cfg.sim.integrator == "fixed"


def test_params_array_carries_the_tables():
    cfg = SimConfig()
    p = cfg.params_array()
    assert p.shape == (P.N_PARAMS,)
    assert p[P.P_MASS] == 2.132 and p[P.P_GRAVITY] == 9.796
    assert p[P.P_FRAME_AREA] == 0.0185 and p[P.P_FRAME_CD] == 0.98
    assert (p[P.P_I1], p[P.P_I2], p[P.P_I3]) == INERTIA
    assert p[P.P_EA] == pytest.approx(2e9 * math.pi * 0.005**2)
    assert p[P.P_DAMPING] == 650.0 and p[P.P_LINEAR_DENSITY] == 0.028
    assert p[P.P_TETHER_DIAM] == 0.01 and p[P.P_TETHER_CD] == 0.98 and p[P.P_TETHER_LENGTH] == 10.0
    assert p[P.P_TETHER_ON] == 1.0
    assert SimConfig(tethered=False).params_array()[P.P_TETHER_ON] == 0.0
    assert SimConfig(tethered=False).n_nodes == 2 and cfg.n_nodes == 9


def test_paper_toml_is_the_default_config():
    cfg = load_config(CONFIGS / "paper.toml")
    assert cfg == SimConfig()
    np.testing.assert_array_equal(cfg.params_array(), SimConfig().params_array())
    np.testing.assert_array_equal(cfg.controller_array(), SimConfig().controller_array())


def test_paper_toml_writes_every_key_out():
    with (CONFIGS / "paper.toml").open("rb") as fh:
        data = tomllib.load(fh)
    expected = to_dict(SimConfig())
    assert set(data) == set(expected)
    for section, values in expected.items():
        if isinstance(values, dict):
            assert set(data[section]) == set(values), section


def test_accurate_toml_only_switches_the_integrator():
    cfg = load_config(CONFIGS / "accurate.toml")
    assert cfg.sim.integrator == "accurate"
    assert cfg == SimConfig().replace(sim={"integrator": "accurate"})
    assert dataclasses.replace(cfg, sim=SimConfig().sim) == SimConfig()


def test_dict_round_trip_and_replace():
    cfg = SimConfig().replace(tether={"n_nodes": 40, "ground": False}, attitude={"mode": "ideal"})
    assert cfg.tether.n_nodes == 40 and cfg.tether.ground is False and cfg.attitude.mode == "ideal"
    assert cfg.tether.length == 10.0  # untouched fields stay
    assert from_dict(to_dict(cfg)) == cfg
    assert SimConfig().replace(tethered=False).tethered is False


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, key",
    [
        ("[vehicle]\nmas = 2.0\n", "vehicle.mas"),  # unknown key
        ("[tether]\nn_node = 9\n", "tether.n_node"),  # unknown key
        ("[vehicles]\nmass = 2.0\n", "vehicles"),  # unknown section
        ("[vehicle]\nmass = \"heavy\"\n", "vehicle.mass"),  # wrong type
        ("[tether]\nn_nodes = 9.5\n", "tether.n_nodes"),  # wrong type
        ("[tether]\nground = 1\n", "tether.ground"),  # wrong type
        ("[attitude]\nmode = 3\n", "attitude.mode"),  # wrong type
        ("tethered = \"yes\"\n", "tethered"),  # wrong type
        ("[vehicle]\nmass = -1.0\n", "vehicle.mass"),
        ("[vehicle]\nmass = 0.0\n", "vehicle.mass"),
        ("[tether]\nlength = 0.0\n", "tether.length"),
        ("[tether]\nlength = -10.0\n", "tether.length"),
        ("[tether]\nyoung_modulus = 0.0\n", "tether.young_modulus"),
        ("[tether]\nyoung_modulus = -2e9\n", "tether.young_modulus"),
        ("[tether]\nn_nodes = 1\n", "tether.n_nodes"),
        ("[tether]\nn_nodes = 0\n", "tether.n_nodes"),
        ("[controller]\nf_min = 40.0\n", "controller.f_min"),  # f_min = f_max
        ("[controller]\nf_min = 30.0\nf_max = 20.0\n", "controller.f_min"),
        ("[attitude]\nmode = \"perfect\"\n", "attitude.mode"),
    ],
)
def test_bad_values_raise_naming_the_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as exc:
        load_config(_write(tmp_path, text))
    assert key in str(exc.value)


def test_bad_values_raise_from_dicts_and_replace():
    with pytest.raises(ConfigError, match="tether.n_nodes"):
        SimConfig().replace(tether={"n_nodes": 1})
    with pytest.raises(ConfigError, match="vehicle.mass"):
        from_dict({"vehicle": {"mass": 0.0}})
    with pytest.raises(ConfigError, match="controller.f_min"):
        from_dict({"controller": {"f_min": 50.0}})
    with pytest.raises(ConfigError, match="attitude.mode"):
        SimConfig().replace(attitude={"mode": "GEOMETRIC"})
    with pytest.raises(ConfigError, match="sim.integrator"):
        SimConfig().replace(sim={"integrator": "rk4"})


def test_invalid_toml_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="c.toml"):
        load_config(_write(tmp_path, "[vehicle\nmass = 2\n"))


def test_partial_file_keeps_other_defaults(tmp_path):
    cfg = load_config(_write(tmp_path, "tethered = false\n[tether]\nn_nodes = 17\n[sim]\nsim_dt = 0.001\n"))
    assert cfg.tethered is False and cfg.tether.n_nodes == 17 and cfg.sim.sim_dt == 0.001
    assert cfg.vehicle == SimConfig().vehicle and cfg.controller == SimConfig().controller
