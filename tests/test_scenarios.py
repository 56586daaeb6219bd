"""The paper's Section 4 runs (``tmav_gym.scenarios``) and the ``tmav`` command (``tmav_gym.cli``)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import types

import numpy as np
import pytest

from tmav_gym import cli, scenarios
from tmav_gym.config import SimConfig

PNG = b"\x89PNG\r\n\x1a\n"
M, G = 2.132, 9.796


def design_gains():
    a = math.log(1.0 / 0.02) / math.pi
    zeta = a / math.sqrt(1.0 + a * a)
    wn = math.pi / (2.0 * math.sqrt(1.0 - zeta * zeta))
    return wn * wn, 2.0 * zeta * wn


K_P, K_D = design_gains()


# ---- the error measure -----------------------------------------------------------------------------


def test_eq26_and_rms_windows():
    t = np.arange(11) * 0.5  # 0 .. 5 s
    e = np.zeros((11, 3))
    e[:, 0], e[:, 1], e[:, 2] = 1.0, 2.0, 3.0
    e[0] = [30.0, 0.0, 0.0]
    np.testing.assert_allclose(scenarios.error_rms(e[1:]), math.sqrt(14.0 / 3.0))
    assert scenarios.rms_over(e, t, (0.5, 5.0)) == pytest.approx(math.sqrt(14.0 / 3.0))
    assert scenarios.rms_over(e, t) == pytest.approx(math.sqrt((900.0 / 3 + 10 * 14.0 / 3) / 11))
    assert math.isnan(scenarios.rms_over(e, t, (6.0, 7.0)))


# ---- one case ---------------------------------------------------------------------------------------


def test_run_case_setup():
    r = scenarios.run_case("free", 3.0, attitude="ideal", duration=1.0)
    assert len(r.t) == 501 and r.t[1] == pytest.approx(0.002)
    np.testing.assert_allclose(r.position[0], [0.0, 0.0, 0.0])  # starts on the ground
    np.testing.assert_allclose(r.error[0], [0.0, 0.0, -10.0])  # commanded to [0, 0, 10]
    assert r.error_eq26[0] == pytest.approx(10.0 / math.sqrt(3.0))
    assert math.isnan(r.rms_hover)  # the run ends before the default hover window starts
    np.testing.assert_allclose(r.tether_force, 0.0)  # free flight: no tether
    # climbing at the thrust limit: r_ddot = f_max / m - g while f is saturated (first ~0.5 s)
    k = 100  # 0.2 s
    z_expected = 0.5 * (40.0 / M - G) * r.t[k] ** 2
    assert r.position[k, 2] == pytest.approx(z_expected, rel=0.02)
    with pytest.raises(ValueError):
        scenarios.run_case("kite", 3.0)


def test_free_flight_hover_error_matches_linear_response():
    """Ideal attitude, free flight, 9 m/s at 0.5 Hz: in the hover the error is the PD loop's response
    to the frame drag 1/2 rho C_d A |u| u, u = 9 sin(pi t). Its fundamental is 8/(3 pi) of the peak,
    and the loop x'' + k4 x' + k3 x = D/m passes it with gain 1/|k3 - w^2 + j k4 w|."""
    r = scenarios.run_case("free", 9.0, attitude="ideal")
    w = 2 * math.pi * 0.5
    drag_1 = 0.5 * 1.225 * 0.98 * 0.0185 * 81.0 * 8.0 / (3.0 * math.pi)
    amp = drag_1 / M / abs(complex(K_P - w * w, K_D * w))
    expected = amp / math.sqrt(2.0) / math.sqrt(3.0)  # RMS of a sinusoid in one axis, eq 26
    assert r.rms_hover == pytest.approx(expected, rel=0.05)
    assert r.hover_window == scenarios.HOVER_WINDOW
    assert np.abs(r.error[:, 1]).max() < 1e-9  # nothing drives Y
    # error grows with the amplitude, about as A^2 (drag is quadratic)
    r3 = scenarios.run_case("free", 3.0, attitude="ideal")
    assert r.rms_hover / r3.rms_hover == pytest.approx(9.0, rel=0.1)


def test_tethered_hover_sags_by_the_tether_weight():
    """No wind, from the hover: the tether hangs straight down from the vehicle with the element at
    the anchor slack, so the vehicle carries 7.5 nodes' weight (7 interior nodes + half the last
    element) and the PD height loop sits lower by that weight / (m k1)."""
    shape = scenarios.tether_shape(0.0, settle=30.0)
    w_node = 0.028 * 10.0 / 8 * G
    expected = 10.0 - 7.5 * w_node / (M * K_P)
    assert shape.last_node_height == pytest.approx(expected, abs=2e-3)
    assert shape.nodes.shape == (9, 3)
    np.testing.assert_allclose(shape.nodes[0], 0.0, atol=1e-12)
    assert abs(shape.nodes[-1, 0]) < 1e-3


def test_constant_wind_pushes_the_tether_downwind():
    s = scenarios.tether_shape(7.0, settle=20.0)
    assert np.all(s.nodes[1:, 0] > 0.0)
    assert s.max_speed_end < 0.05  # settled


# ---- claims -----------------------------------------------------------------------------------------


def _fake(config, a, total, hover):
    t = np.zeros(1)
    return scenarios.CaseResult(config, a, t, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), total, hover,
                                (5.0, 10.0), 3.0, "ideal", "fixed")


def test_claims_logic():
    shapes = [scenarios.TetherShape(v, np.array([[0, 0, 0], [0, 0, z]], float), 0.0)
              for v, z in ((0, 9.8), (3, 9.7), (5, 9.6))]
    cases = [_fake("free", a, 1.0 + a, 0.1 * a) for a in (3.0, 5.0)] + \
            [_fake("tethered", a, 1.0, 0.01) for a in (3.0, 5.0)]
    c = scenarios.check_claims(cases, shapes)
    assert c["tethered_below_free_every_amplitude"] == {"rms_total": True, "rms_hover": True}
    assert c["free_error_grows_with_amplitude"] == {"rms_total": True, "rms_hover": True}
    assert c["last_node_lowers_as_wind_grows"] is True
    cases[2] = _fake("tethered", 3.0, 5.0, 0.01)  # worse than free at 3 m/s (total only)
    cases[1] = _fake("free", 5.0, 6.0, 0.2)  # hover error no longer growing: 0.3 then 0.2
    cases[0] = _fake("free", 3.0, 4.0, 0.3)
    shapes[2] = scenarios.TetherShape(5.0, np.array([[0, 0, 0], [0, 0, 9.75]], float), 0.0)
    c = scenarios.check_claims(cases, shapes)
    assert c["tethered_below_free_every_amplitude"] == {"rms_total": False, "rms_hover": True}
    assert c["free_error_grows_with_amplitude"] == {"rms_total": True, "rms_hover": False}
    assert c["last_node_lowers_as_wind_grows"] is False


# ---- the command ------------------------------------------------------------------------------------

QUICK = ["--duration", "1.0", "--hover-start", "0.5", "--fig5-settle", "1.0"]


def test_reproduce_json(capsys, tmp_path):
    out = tmp_path / "fig"
    assert cli.main(["reproduce", "--json", "--out", str(out), "--attitude", "ideal", *QUICK]) == 0
    text = capsys.readouterr().out
    data = json.loads(text)  # only JSON on stdout
    assert {"cases", "claims", "figures"} <= set(data)
    cases = data["cases"]
    assert len(cases) == 8
    assert sorted((c["config"], c["wind_amplitude"]) for c in cases) == sorted(
        (c, a) for c in ("free", "tethered") for a in (3.0, 5.0, 7.0, 9.0))
    for c in cases:
        assert {"config", "wind_amplitude", "rms_total", "rms_hover"} <= set(c)
        assert isinstance(c["wind_amplitude"], float)
        assert 0.0 < c["rms_hover"] < c["rms_total"] < 10.0  # the climb dominates the total
        assert c["hover_window"] == [0.5, 1.0]
        assert c["attitude"] == "ideal"
    claims = data["claims"]
    for key in ("tethered_below_free_every_amplitude", "free_error_grows_with_amplitude"):
        assert set(claims[key]) == {"rms_total", "rms_hover"}
        assert all(isinstance(v, bool) for v in claims[key].values())
    assert isinstance(claims["last_node_lowers_as_wind_grows"], bool)
    assert len(data["fig5"]["last_node_height"]) == len(scenarios.FIG5_WIND_SPEEDS)
    assert len(data["figures"]) == 3
    for f in data["figures"]:
        with open(f, "rb") as fh:
            head = fh.read(8)
        assert head == PNG
        assert (out / f.split("/")[-1]).stat().st_size > 10_000


def test_reproduce_table(capsys, tmp_path):
    assert cli.main(["reproduce", "--out", str(tmp_path), "--config", str(_configs() / "paper.toml"), *QUICK]) == 0
    text = capsys.readouterr().out
    assert "hover = t in [0.5, 1] s" in text
    assert text.count("free ") >= 4 and text.count("tethered ") >= 4
    assert "last node lowers as the wind grows" in text
    assert "fig4_error.png" in text and "fig5_tether_geometry.png" in text


def test_reproduce_bad_config_is_reported(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[tether]\nn_nodes = 1\n")
    assert cli.main(["reproduce", "--config", str(bad), "--out", str(tmp_path)]) == 2
    assert "tether.n_nodes" in capsys.readouterr().err


def _configs():
    from pathlib import Path

    return Path(__file__).resolve().parents[1] / "configs"


def test_delegated_commands_report_missing_modules(capsys, monkeypatch):
    monkeypatch.setitem(cli.DELEGATED, "train", ("agents.no_such_module_xyz", "cli", "train"))
    assert cli.main(["train", "--steps", "10"]) == 2
    err = capsys.readouterr().err
    assert "agents.no_such_module_xyz" in err and "missing" in err


def test_delegated_commands_pass_their_arguments(monkeypatch):
    seen = {}
    fake = types.ModuleType("tmav_fake_bench")
    fake.main = lambda argv: seen.setdefault("argv", argv) and 0
    monkeypatch.setitem(sys.modules, "tmav_fake_bench", fake)
    monkeypatch.setitem(cli.DELEGATED, "bench", ("tmav_fake_bench", "main", "bench"))
    assert cli.main(["bench", "--n", "3", "-x", "file"]) == 0
    assert seen["argv"] == ["--n", "3", "-x", "file"]


def test_every_subcommand_is_in_the_parser():
    parser = cli.build_parser()
    choices = parser._subparsers._group_actions[0].choices
    assert {"reproduce", "bench", "train", "evaluate", "replay"} <= set(choices)
    assert cli.DELEGATED["bench"][:2] == ("tmav_gym.bench", "main")
    assert cli.DELEGATED["train"][:2] == ("agents.train_ppo", "cli")
    assert cli.DELEGATED["evaluate"][:2] == ("agents.evaluate", "cli")
    assert cli.DELEGATED["replay"][:2] == ("agents.replay", "cli")


def test_help_is_lazy():
    code = ("import sys; from tmav_gym import cli\n"
            "try:\n    cli.main(['--help'])\nexcept SystemExit as e:\n    assert e.code == 0\n"
            "heavy = [m for m in ('numba', 'matplotlib', 'scipy', 'tmav_gym.sim', 'tmav_gym.scenarios') "
            "if m in sys.modules]\n"
            "print('HEAVY', heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "reproduce" in out and "HEAVY []" in out


def test_run_case_respects_the_config_integrator():
    r = scenarios.run_case("tethered", 3.0, base_config=SimConfig().replace(sim={"integrator": "accurate"}),
                           duration=0.2)
    assert r.integrator == "accurate"
    assert np.all(np.isfinite(r.position))
