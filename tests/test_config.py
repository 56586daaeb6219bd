"""The typed configuration layer: the paper's values as defaults, every shipped TOML file loading, and errors
naming the file, the key's path and the reason (simulator, env and training tables)."""

from __future__ import annotations

import dataclasses
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from agents.train_ppo import load_train_config
from tmav_gym.config import (ConfigError, Section, SimConfig, TetherParams, build, from_dict, load_config, load_toml,
                             number, span, table, to_dict, vector)
from tmav_gym.envs._settings import build_settings
from tmav_gym.physics import params as P

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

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
    data = load_toml(CONFIGS / "paper.toml")
    expected = to_dict(SimConfig())
    assert set(data) == set(expected)
    for section, values in expected.items():
        if isinstance(values, dict):
            assert set(data[section]) == set(values), section


def test_accurate_toml_only_switches_the_integrator():
    assert load_toml(CONFIGS / "accurate.toml") == {"sim": {"integrator": "accurate"}}  # only what differs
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


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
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
    with pytest.raises(ConfigError, match="nothing.toml: config file not found"):
        load_config(tmp_path / "nothing.toml")


def test_partial_file_keeps_other_defaults(tmp_path):
    cfg = load_config(_write(tmp_path, "tethered = false\n[tether]\nn_nodes = 17\n[sim]\nsim_dt = 0.001\n"))
    assert cfg.tethered is False and cfg.tether.n_nodes == 17 and cfg.sim.sim_dt == 0.001
    assert cfg.vehicle == SimConfig().vehicle and cfg.controller == SimConfig().controller


@pytest.mark.parametrize(
    "loader, text, message",
    [
        (load_config, "[tether]\nyoung_modulus = -1\n", "tether.young_modulus: must be > 0 Pa, got -1"),
        (load_config, "[tether]\nyoung_modulus = 2e15\n", "tether.young_modulus: must be at most 1e+12 Pa (stiffer than any cable"),
        (load_config, "[tether]\nn_nodes = 1\n", "tether.n_nodes: must be >= 2 (anchor and vehicle), got 1"),
        (load_config, "[tether]\nn_node = 9\n", "tether.n_node: unknown key; known: damping, diameter"),
        (load_config, "[vehicle]\ninertia = [0.06, 0.0, 0.1]\n", "vehicle.inertia[1]: must be > 0, got 0.0"),
        (load_config, "[vehicle]\ninertia = [0.06, 0.07]\n", "vehicle.inertia: must be 3 numbers, got [0.06, 0.07]"),
        (load_config, "[vehicle]\nmass = inf\n", "vehicle.mass: must be finite, got inf"),
        (load_config, "[controller]\nf_min = 50.0\n", "controller.f_min: must be below f_max = 40.0 N, got 50.0"),
        (load_config, "[sim]\nintegrator = \"rk4\"\n", "sim.integrator: must be one of 'fixed', 'accurate', got 'rk4'"),
        (load_config, "[sim]\nsubsteps = true\n", "sim.substeps: must be an integer, got True"),
        (load_config, "tethered = 1\n", "tethered: must be true or false, got 1"),
        (load_config, "vehicle = 3\n", "vehicle: must be a table, got 3"),
        (load_train_config, "[ppo]\nbatch_sise = 4096\n", "ppo.batch_sise: unknown key; known: batch_size,"),
        (load_train_config, "[ppo]\nbatch_size = 0\n", "ppo.batch_size: must be > 0, got 0"),
        (load_train_config, "[ppo]\ngamma = 1.5\n", "ppo.gamma: must be at most 1, got 1.5"),
        (load_train_config, "[ppo]\nlearning_rate = \"fast\"\n", "ppo.learning_rate: must be a number, got 'fast'"),
        (load_train_config, "[ppo]\nnet_arch = { pi = [64, 0] }\n", "ppo.net_arch.pi[1]: must be > 0, got 0"),
        (load_train_config, "[ppo]\nnet_arch = { qf = [64] }\n", "ppo.net_arch.qf: unknown key; known: pi, vf"),
        (load_train_config, "[run]\nname = 3\n", "run.name: must be a string, got 3"),
        (load_train_config, "[runs]\nseed = 1\n", "runs: unknown key; known: env, ppo, run"),
        (load_train_config, "[env]\nctrl_dt = 0.003\n", "env.ctrl_dt: must be a positive multiple of the physics step"),
        (load_train_config, "[env]\nwindd = 3\n", "env.windd: unknown key"),
        (load_train_config, "[env]\nwind = { type = \"random\", amplitude = [5.0, 1.0] }\n", "env.wind.amplitude: must have low <= high"),
        (load_train_config, "[env]\nturbulence = { dt = 1e-7 }\n", "env.turbulence.dt: must be >= 0.001 s"),
        (load_train_config, "[env]\ntarget_range = { height = [8.0, 9.0] }\n", "env.target_range.radius: missing"),
    ],
)
def test_an_error_says_the_file_the_keys_path_and_the_reason(tmp_path, loader, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        loader(path)
    assert str(exc.value).startswith(f"{path}: {message}"), str(exc.value)
    assert "\n" not in str(exc.value)


def test_defaults_are_built_per_instance():
    @dataclasses.dataclass(frozen=True)
    class Inner(Section):
        span_m: tuple[float, float] = span((0.0, 1.0), ge=0.0)

    @dataclasses.dataclass(frozen=True)
    class Outer(Section):
        inner: Inner = table(Inner)
        point: tuple[float, float, float] = vector(2.0, scalar=True)

    a, b = Outer(), Outer()
    assert a.inner == b.inner and a.point == (2.0, 2.0, 2.0)
    assert a.inner is not b.inner  # each instance gets its own table
    assert SimConfig().tether is not SimConfig().tether
    assert build(Outer, {"inner": {"span_m": 3}}).inner.span_m == (3.0, 3.0)  # one number: (x, x)
    with pytest.raises(ConfigError, match=r"^inner\.span_m: must have low <= high, got \[2, 1\]$"):
        build(Outer, {"inner": {"span_m": [2, 1]}})
    with pytest.raises(ConfigError, match=r"^inner\.span_m: must be >= 0, got \[-1, 1\]$"):
        build(Outer, {"inner": {"span_m": [-1, 1]}})
    with pytest.raises(ConfigError, match=r"^point\[2\]: must be a number, got 'x'$"):
        build(Outer, {"point": [1, 2, "x"]})


def test_a_field_without_a_default_must_be_given():
    @dataclasses.dataclass(frozen=True)
    class Needs(Section):
        radius_m: float = number(ge=0.0)

    assert build(Needs, {"radius_m": 2}).radius_m == 2.0
    with pytest.raises(ConfigError, match=r"^radius_m: missing"):
        build(Needs, {})


def test_values_are_stored_in_one_form():
    cfg = from_dict({"vehicle": {"mass": 2, "inertia": np.array([1, 2, 3])}, "tether": {"n_nodes": np.int64(5)}})
    assert type(cfg.vehicle.mass) is float and cfg.vehicle.inertia == (1.0, 2.0, 3.0)
    assert type(cfg.tether.n_nodes) is int
    assert TetherParams(n_nodes=5) == cfg.tether and hash(TetherParams(n_nodes=5)) == hash(cfg.tether)


def test_a_config_error_keeps_its_parts_through_pickling():
    err = ConfigError("must be > 0, got -1", "young_modulus").within("tether").in_file("x.toml")
    assert str(err) == "x.toml: tether.young_modulus: must be > 0, got -1"
    back = pickle.loads(pickle.dumps(err))
    assert (back.reason, back.path, back.source, str(back)) == (err.reason, err.path, err.source, str(err))
    assert isinstance(back, ValueError)


def test_only_the_config_layer_reads_toml():
    readers = sorted(str(p.relative_to(ROOT)) for folder in ("tmav_gym", "agents", "benchmarks")
                     for p in (ROOT / folder).rglob("*.py") if "tomllib" in p.read_text())
    assert readers == ["tmav_gym/config.py"]


# ---- every TOML file the project ships, and the training tables

TOML_FILES = sorted(ROOT.glob("configs/**/*.toml")) + sorted(ROOT.glob("agents/policies/*/config.toml"))


def _kind(path: Path) -> str:
    """train (has [ppo] or [run], or is named as one), env (has [env]) or sim (the simulator's sections only)."""
    data = load_toml(path)
    if {"ppo", "run"} & set(data) or path.name.startswith("train_") or "experiments" in path.parts \
            or "policies" in path.parts:
        return "train"
    return "env" if "env" in data else "sim"


def test_the_files_are_found():
    kinds = [_kind(p) for p in TOML_FILES]
    assert len(TOML_FILES) >= 30 and {"train", "env", "sim"} <= set(kinds)


@pytest.mark.parametrize("path", TOML_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_toml_loads(path):
    kind = _kind(path)
    if kind == "train":
        cfg = load_train_config(path)
        assert set(cfg) == {"env", "ppo", "run"} and cfg["run"]["name"]
    else:
        settings = build_settings(config=path)
        assert isinstance(settings.cfg, SimConfig)
        if kind == "sim":
            assert load_config(path) == settings.cfg


def test_an_error_in_the_env_config_a_training_config_names_is_reported_in_that_file(tmp_path):
    sim = tmp_path / "sim.toml"
    sim.write_text("[tether]\nlength = -1.0\n")
    path = _write(tmp_path, f"[env]\nconfig = {str(sim)!r}\n", "train_x.toml")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(sim))}: tether\.length: must be > 0, got -1\.0$"):
        load_train_config(path)


def test_training_defaults_are_fresh_per_load(tmp_path):
    path = _write(tmp_path, "[ppo]\nnum_envs = 8\n", "train_x.toml")
    first = load_train_config(path)
    first["ppo"]["net_arch"].append(7)
    first["env"]["wind"] = "none"
    second = load_train_config(path)
    assert second["ppo"]["net_arch"] == [64, 64] and second["env"] == {}
    assert second["ppo"]["num_envs"] == 8 and second["run"]["name"] == "x"
