"""``tmav replay`` (agents/replay.py): play policies on one wind/seed, one .rrd, read it back headless."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from agents.policy import load_policy
from agents.replay import cli, play, play_all
from tmav_gym.replay import read_component, read_recording

SECONDS = 1.0
STEPS = 50  # 1 s at 0.02 s
ARGS = ["--policy", "paper", "--policy", "paper+I+FF", "--config", "tethered", "--wind", "paper-9",
        "--seed", "0", "--seconds", str(SECONDS)]
NAMES = ("paper", "paper_I_FF")


def independent_run(spec: str, config: str = "tethered", wind: str = "paper-9", seed: int = 0,
                    seconds: float = SECONDS) -> dict[str, np.ndarray]:
    """The same episode as ``agents.evaluate.run_episodes`` plays it, infos read from the step's
    per-env info dicts (``info_keys="full"``) rather than ``last_info``."""
    from tmav_gym.envs import TetheredHoverSB3VecEnv

    policy = load_policy(spec)
    kwargs = dict(policy.env_kwargs)
    kwargs.update(tethered=(config == "tethered"), wind=wind, episode_seconds=seconds)
    vec = TetheredHoverSB3VecEnv(num_envs=1, info_keys="full", **kwargs)
    vec.seed(seed)
    policy.start(vec)
    obs = vec.reset()
    pos, rms, times = [vec.last_info["position"][0].copy()], [float(vec.last_info["rms_error"][0])], [0.0]
    dones = None
    while True:
        obs, _, dones, infos = vec.step(policy.act(vec, obs, dones))
        pos.append(np.array(infos[0]["position"]))
        rms.append(float(infos[0]["rms_error"]))
        times.append(float(infos[0]["time"]))
        if dones[0]:
            return {"position": np.array(pos), "rms_error": np.array(rms), "time": np.array(times),
                    "episode_rms_error": infos[0]["episode_rms_error"]}


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    png = out / "replay.png"
    code = cli([*ARGS, "--out", str(out), "--png", str(png)])
    assert code == 0
    path = out / "tethered_paper-9_seed0.rrd"
    return path, png, read_recording(path)


def test_one_file_with_both_episodes(recording, capsys):
    path, _, rec = recording
    assert path.is_file() and path.stat().st_size > 0
    assert rec["episodes"] == sorted(NAMES)
    for name in NAMES:
        for ent in ("world/vehicle", "world/tether", "world/tether/nodes", "world/anchor", "world/trail",
                    "plots/rms_error", "plots/tension", "plots/position_error"):
            assert f"/{name}/{ent}" in rec["entities"], (name, ent)
    # reset frame (t = 0) + one frame per control step, up to and including the terminal one
    tl = rec["timelines"]["sim_time"]
    assert tl["frames"] == STEPS + 1
    assert tl["start"] == 0.0 and tl["end"] == pytest.approx(SECONDS)
    assert rec["entities"]["/paper/world/vehicle"]["rows"] == STEPS + 1


def test_values_are_what_the_env_produced(recording):
    path, _, _ = recording
    for spec, name in zip(("paper", "paper+I+FF"), NAMES):
        ref = independent_run(spec)
        assert len(ref["time"]) == STEPS + 1
        t, rms = read_component(path, f"{name}/plots/rms_error", "Scalars:scalars")
        t = t[np.isfinite(t)]
        rms = np.array([v[0] for v in rms[-len(t):]])
        np.testing.assert_allclose(t, ref["time"], atol=1e-9)
        np.testing.assert_allclose(rms, ref["rms_error"], rtol=1e-12, atol=1e-12)
        # the last frame is the terminal step, not the auto-reset start of the next episode
        t, tr = read_component(path, f"{name}/world/vehicle", "Transform3D:translation")
        last = np.asarray(tr[-1]).reshape(3)
        np.testing.assert_allclose(last, ref["position"][-1], rtol=0, atol=1e-5)  # float32 in the file
        assert not np.allclose(last, ref["position"][0], atol=1e-3)
        # episode RMS error (eq 26 over the steps) from the recorded frames
        assert np.sqrt(np.mean(ref["rms_error"][1:] ** 2)) == pytest.approx(ref["episode_rms_error"], rel=1e-9)


def test_same_start_and_wind_for_every_policy():
    played = play_all(["paper", "paper+I+FF"], config="tethered", wind="paper-9", seed=0, seconds=0.1)
    a, b = (played[n].episode for n in NAMES)
    np.testing.assert_array_equal(a["position"][0], b["position"][0])
    np.testing.assert_array_equal(a["tether_nodes"][0], b["tether_nodes"][0])
    np.testing.assert_allclose(a["wind"], b["wind"], rtol=0, atol=1e-12)  # same wind history (position-independent)
    for pl in played.values():
        ep = pl.episode
        assert pl.n_steps == 5 and pl.truncated and ep["time"].shape == (6,)
        assert np.isnan(ep["action"][0]).all() and np.isfinite(ep["action"][1:]).all()
        # per-element tension (eqs 8-10) ends at the vehicle / anchor tensions of the info
        et = ep["element_tension"]
        np.testing.assert_allclose(et[:-1, -1], ep["tether_tension"][:-1], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(et[:-1, 0], ep["anchor_tension"][:-1], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(et[-1, [0, -1]], [ep["anchor_tension"][-1], ep["tether_tension"][-1]], rtol=0.05)


def test_png(recording):
    _, png, _ = recording
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_bad_policy_path_exits_2(tmp_path, capsys):
    code = cli(["--policy", str(tmp_path / "nope"), "--out", str(tmp_path), "--seconds", "0.1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "not a saved policy" in err and "nope" in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.rrd"))


def test_bad_wind_exits_2(tmp_path, capsys):
    assert cli(["--policy", "paper", "--wind", "hurricane", "--out", str(tmp_path), "--seconds", "0.1"]) == 2
    assert "wind" in capsys.readouterr().err


def test_missing_rerun_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    assert cli(["--policy", "paper", "--out", str(tmp_path), "--seconds", "0.1"]) == 2
    assert "rerun-sdk" in capsys.readouterr().err


def test_free_flight(tmp_path, capsys):
    out = tmp_path / "free.rrd"
    assert cli(["--policy", "paper", "--config", "free", "--wind", "paper-5", "--seconds", "0.2", "--out", str(out)]) == 0
    assert f"Wrote {out}; open it with: rerun {out}" in capsys.readouterr().out
    rec = read_recording(out)
    assert rec["episodes"] == ["paper"]
    assert "/paper/world/vehicle" in rec["entities"]
    assert not [e for e in rec["entities"] if "tether" in e or "anchor" in e or e.endswith("/tension")]
    assert rec["timelines"]["sim_time"]["frames"] == 11


def test_tmav_dispatches_to_agents_replay(tmp_path):
    from agents.cli import DELEGATED, main

    assert DELEGATED["replay"][:2] == ("agents.replay", "cli")
    assert main(["replay", "--policy", "paper", "--seconds", "0.04", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "tethered_paper-9_seed0.rrd").is_file()


def test_play_reports_the_end(capsys):
    pl = play("paper", seconds=0.1)
    assert pl.end_reason == "time limit" and pl.episode["time"][-1] == pytest.approx(0.1)


def test_screenshot_without_a_viewer_is_a_clear_error(recording, tmp_path, monkeypatch, capsys):
    from agents import replay as ar

    monkeypatch.setattr(ar, "_rerun_executable", lambda: None)
    with pytest.raises(ar.ScreenshotError, match="no 'rerun' executable"):
        ar.screenshot(recording[0], tmp_path / "shot.png")
    code = cli(["--policy", "paper", "--seconds", "0.04", "--out", str(tmp_path), "--screenshot", str(tmp_path / "s.png")])
    assert code == 2
    cap = capsys.readouterr()
    assert "no screenshot" in cap.err and "Traceback" not in cap.err
    assert (tmp_path / "tethered_paper-9_seed0.rrd").is_file() and "Wrote" in cap.out


def test_png_of_a_winch_policy_has_the_winch_panels(tmp_path, monkeypatch):
    """``--png`` of a winch policy beside a fixed-tether one: a third column with the paid-out
    length, the pay-out rate and the drum's load cell, drawn from the winch episode."""
    from matplotlib.figure import Figure

    panels = {}
    save = Figure.savefig

    def keep(fig, *args, **kwargs):
        for ax in fig.axes:
            if ax.get_title():
                panels[ax.get_title()] = len(ax.lines)
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    png = tmp_path / "winch.png"
    code = cli(["--policy", "paper+I+FF+length", "--policy", "paper+I+FF", "--seconds", "0.4", "--out", str(tmp_path),
                "--png", str(png)])
    assert code == 0 and png.is_file()
    for title in ("paid-out length (m)", "pay-out rate (m/s)", "drum load cell (N)"):
        assert panels.get(title) == 1, (title, panels)  # the winch episode's line only
    assert panels["thrust |F| (N)"] == 2
    panels.clear()
    assert cli([*ARGS, "--seconds", "0.2", "--out", str(tmp_path), "--png", str(tmp_path / "fixed.png")]) == 0
    assert "paid-out length (m)" not in panels and panels["thrust |F| (N)"] == 2


def test_a_task_episode_is_replayed_as_tmav_evaluate_plays_it(tmp_path, capsys):
    """``--task``: the task's episode keywords (``agents.evaluate.task_episode``) for each policy, the
    file named after the task; a winch task's fixed-tether version for a policy without a drum."""
    from agents.evaluate import task_episode
    from tmav_gym import WINCH_TASKS

    code = cli(["--task", "winch_takeoff", "--policy", "paper+I+FF+tension+ramp", "--policy", "paper",
                "--seconds", "0.4", "--out", str(tmp_path)])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "tethered_winch_takeoff_seed0.rrd").is_file()
    winch = play("paper+I+FF+tension+ramp", task="winch_takeoff", seconds=0.4)
    assert winch.env_kwargs["winch"] and winch.env_kwargs["start"] == "takeoff"
    assert {k: winch.env_kwargs[k] for k in WINCH_TASKS["winch_takeoff"] if k != "episode_seconds"} == \
        {k: v for k, v in task_episode(load_policy("paper+I+FF+tension+ramp"), "winch_takeoff").items()
         if k != "episode_seconds"}
    fixed = play("paper", task="winch_takeoff", seconds=0.4)
    assert fixed.env_kwargs["start"] == "takeoff" and not fixed.env_kwargs.get("winch", False)
    # a given --wind overrides the task's
    assert play("paper", task="wind_rejection", wind="none", seconds=0.1).env_kwargs["wind"] == "none"
    assert play("paper", task="wind_rejection", seconds=0.1).env_kwargs["wind"] != "paper-9"


def test_a_task_a_policy_cannot_play_exits_2(tmp_path, capsys):
    assert cli(["--task", "winch_reach", "--policy", "paper+I+FF", "--seconds", "0.1", "--out", str(tmp_path)]) == 2
    assert "beyond the fixed tether's reach" in capsys.readouterr().err
    assert cli(["--task", "winch_takeoff", "--config", "free", "--policy", "paper", "--seconds", "0.1",
                "--out", str(tmp_path)]) == 2
    assert "tethered only" in capsys.readouterr().err
    with pytest.raises(ValueError, match="task must be one of"):
        play("paper", task="hover", seconds=0.1)
    assert not list(tmp_path.glob("*.rrd"))


def test_a_task_replaces_every_episode_keyword_of_a_trained_policy():
    """A policy trained on one task's episodes replays another task's exactly as ``tmav evaluate``
    plays it: none of its training episodes' keywords (target range, turbulence, ...) is kept."""
    from agents.evaluate import EPISODE_KEYS, SHIPPED
    from tmav_gym import TASKS

    spec = str(SHIPPED / "residual_dob_tethered")
    policy = load_policy(spec)
    assert "turbulence" in policy.env_kwargs and "turbulence" not in TASKS["recovery"]
    played = play(spec, task="recovery", seconds=0.1)
    expected = {k: v for k, v in policy.env_kwargs.items() if k not in EPISODE_KEYS}
    expected.update(TASKS["recovery"], tethered=True, episode_seconds=0.1)
    assert played.env_kwargs == expected
