"""The paper's Section 4 runs (``tmav_gym.scenarios``) and the ``tmav`` command (``agents.cli``)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import types

import numpy as np
import pytest

from agents import cli
from tmav_gym import scenarios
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


def test_static_hover_is_the_tether_weight_over_m_k1():
    """Still air, the tether at rest below the vehicle: 7 interior nodes hang from it (tension 7 node
    weights in the vehicle's element), the anchor's element is slack, and eq 17 adds half of the
    vehicle's element: a pull of 7.5 node weights, e_z = -pull / (m k1)."""
    st = scenarios.static_hover()
    w_node = 0.028 * 10.0 / 8 * G
    assert st.m_k1 == pytest.approx(M * K_P, rel=1e-12)
    assert st.tension == pytest.approx(7.0 * w_node, rel=1e-9)
    assert st.half_element_weight == pytest.approx(0.5 * w_node, rel=1e-12)
    assert st.pull == pytest.approx(7.5 * w_node, rel=1e-9)
    assert st.height_error == pytest.approx(-7.5 * w_node / (M * K_P), rel=1e-9)  # -0.1916 m
    np.testing.assert_allclose(st.nodes[-1], [0.0, 0.0, 10.0 + st.height_error], atol=1e-9)
    np.testing.assert_allclose(st.nodes[:, :2], 0.0, atol=1e-9)  # a vertical column
    # a taut tether (target above L): the vehicle stops a fraction of a millimetre above L
    taut = scenarios.static_hover(target=(0.0, 0.0, 11.0))
    assert 10.0 < 11.0 + taut.height_error < 10.001
    assert taut.pull == pytest.approx(taut.m_k1 * -taut.height_error, rel=1e-6)


def test_settled_hover_is_the_static_prediction_at_3_m_s():
    """3 m/s, continued to the settled window: the mean e_z there is the still-air static prediction.

    Tolerance 1 mm (0.5 % of the sag): at 3 m/s the cable's drag changes the mean pull by < 0.01 N
    (< 0.75 mm) and the mean still drifts < 0.1 mm from [30, 40] s to [40, 60] s; a missing half
    element in eq 17 would be 13 mm, and the paper's window still holds 255 mm of take-off."""
    r = scenarios.run_case("tethered", 3.0, settled_window=scenarios.SETTLED_WINDOW)
    st = scenarios.static_hover()
    assert r.settled_window == scenarios.SETTLED_WINDOW and r.t[-1] == pytest.approx(40.0)
    assert r.settled_mean_error[2] == pytest.approx(st.height_error, abs=1e-3)
    pull = -r.mean_tether_force(r.settled_window)[2]
    assert pull == pytest.approx(st.pull, abs=0.01)
    assert r.hover_mean_error[2] < st.height_error - 0.2  # the take-off transient in [6, 10] s
    row, = scenarios.sag_budget([r], st)
    assert row["settled_mean_e_z"] == r.settled_mean_error[2]
    assert row["takeoff_transient"] == pytest.approx(r.hover_mean_error[2] - r.settled_mean_error[2])
    assert row["static_height_error"] == st.height_error


def test_settled_hover_at_9_m_s_adds_the_cable_drag_pull():
    """9 m/s: the wind's drag on the swinging cable pulls down by about as much again as its weight
    (measured 2.65 N more), and the PD balance m k1 mean(e_z) = mean(F_t,z) still holds: within
    1 mm, the size of the window-end terms (m k2 e_z and m v_z over 10 s) and of the drift left."""
    r = scenarios.run_case("tethered", 9.0, settled_window=scenarios.SETTLED_WINDOW)
    st = scenarios.static_hover()
    row, = scenarios.sag_budget([r], st)
    assert 2.0 < row["cable_drag_pull"] < 3.5
    assert row["settled_mean_e_z"] == pytest.approx(row["pull_height_error"], abs=1e-3)
    assert row["settled_mean_e_z"] < st.height_error - 0.15  # the static prediction alone falls short
    assert abs(r.rms_settled - r.rms_hover) < 0.05  # at 9 m/s the take-off is nearly gone by 6-10 s


def test_continuing_a_run_keeps_the_paper_numbers():
    short = scenarios.run_case("tethered", 3.0, duration=1.0, hover_window=(0.5, 1.0))
    long = scenarios.run_case("tethered", 3.0, duration=1.0, hover_window=(0.5, 1.0), settled_window=(1.5, 2.0))
    assert len(short.t) == 501 and len(long.t) == 1001
    np.testing.assert_array_equal(long.position[:501], short.position)
    for key in ("rms_total", "rms_hover", "climb_settling_time", "rms_hover_about_mean", "duration"):
        assert getattr(long, key) == getattr(short, key)
    a, b = long.summary(), short.summary()
    assert a["final_position"] == b["final_position"] and a["hover_mean_error"] == b["hover_mean_error"]
    assert math.isnan(short.rms_settled) and b["settled_window"] is None
    assert long.rms_settled == pytest.approx(scenarios.rms_over(long.error, long.t, (1.5, 2.0)))
    m = (long.t >= 1.5 - 1e-9) & (long.t <= 2.0 + 1e-9)
    np.testing.assert_allclose(long.settled_mean_error, long.error[m].mean(axis=0))
    # one whole wind period (2 s) in the long run, none in the short one
    np.testing.assert_allclose(long.period_mean_e_z, [long.error[:1000, 2].mean()])
    assert len(short.period_mean_e_z) == 0
    with pytest.raises(ValueError):
        scenarios.run_case("free", 3.0, duration=1.0, settled_window=(2.0, 1.0))


def test_constant_wind_pushes_the_tether_downwind():
    s = scenarios.tether_shape(7.0, settle=20.0)
    assert np.all(s.nodes[1:, 0] > 0.0)
    assert s.max_speed_end < 0.05  # settled


# ---- claims -----------------------------------------------------------------------------------------


def _fake(config, a, total, hover, settled=math.nan):
    t = np.zeros(1)
    return scenarios.CaseResult(config, a, t, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), total, hover,
                                (5.0, 10.0), 3.0, "ideal", "fixed", rms_settled=settled)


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
    # the settled window joins the claims when every case has one
    cases = [_fake("free", a, 1.0 + a, 0.1 * a, 0.1 * a) for a in (3.0, 5.0)] + \
            [_fake("tethered", a, 1.0, 0.01, 0.4) for a in (3.0, 5.0)]
    c = scenarios.check_claims(cases, shapes)
    assert c["tethered_below_free_every_amplitude"] == {"rms_total": True, "rms_hover": True, "rms_settled": False}
    assert c["free_error_grows_with_amplitude"]["rms_settled"] is True


# ---- the command ------------------------------------------------------------------------------------

QUICK = ["--duration", "1.0", "--hover-start", "0.5", "--fig5-settle", "1.0"]


@pytest.fixture
def quick_settled(monkeypatch):
    """The command's settled window shortened to [1.5, 2] s (it has no option for it)."""
    full = scenarios.reproduce
    monkeypatch.setattr(scenarios, "reproduce", lambda *a, **k: full(*a, settled_window=(1.5, 2.0), **k))


def test_reproduce_json(capsys, tmp_path, quick_settled):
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
        assert c["settled_window"] == [1.5, 2.0]
        assert c["duration"] == 1.0 and c["rms_settled"] > 0.0 and len(c["settled_mean_error"]) == 3
        assert c["wind_period_mean_e_z"]["period"] == 2.0 and len(c["wind_period_mean_e_z"]["values"]) == 1
        assert c["attitude"] == "ideal"
    claims = data["claims"]
    for key in ("tethered_below_free_every_amplitude", "free_error_grows_with_amplitude"):
        assert set(claims[key]) == {"rms_total", "rms_hover", "rms_settled"}
        assert all(isinstance(v, bool) for v in claims[key].values())
    assert isinstance(claims["last_node_lowers_as_wind_grows"], bool)
    sag = data["sag"]
    assert sag["static"]["height_error"] == pytest.approx(-sag["static"]["pull"] / sag["static"]["m_k1"])
    assert [row["wind_amplitude"] for row in sag["per_amplitude"]] == [3.0, 5.0, 7.0, 9.0]
    for row in sag["per_amplitude"]:
        assert row["cable_drag_pull"] == pytest.approx(row["settled_pull"] - row["static_pull"])
    assert data["settings"]["settled_window"] == [1.5, 2.0] and data["settings"]["run_length"] == 2.0
    assert len(data["fig5"]["last_node_height"]) == len(scenarios.FIG5_WIND_SPEEDS)
    assert len(data["figures"]) == 3
    for f in data["figures"]:
        with open(f, "rb") as fh:
            head = fh.read(8)
        assert head == PNG
        assert (out / f.split("/")[-1]).stat().st_size > 10_000


def test_reproduce_table(capsys, tmp_path, quick_settled):
    assert cli.main(["reproduce", "--out", str(tmp_path), "--config", str(_configs() / "paper.toml"), *QUICK]) == 0
    text = capsys.readouterr().out
    assert "hover = t in [0.5, 1] s" in text
    assert "window t in [1.5, 2] s" in text and "mean e_z settled [m]" in text
    assert "why the tethered vehicle hangs low" in text and "predicted e_z = -0.1916 m" in text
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
    assert cli.DELEGATED["bench"][:2] == ("benchmarks.speed", "main")
    assert cli.DELEGATED["train"][:2] == ("agents.train_ppo", "cli")
    assert cli.DELEGATED["evaluate"][:2] == ("agents.evaluate", "cli")
    assert cli.DELEGATED["replay"][:2] == ("agents.replay", "cli")


def test_help_is_lazy():
    code = ("import sys; from agents import cli\n"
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
