"""Tests of the Rerun replay (tmav_gym/replay.py): record synthetic episodes, read the .rrd back headless."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from tmav_gym import replay
from tmav_gym.replay import EpisodeBuffer, read_component, read_recording, record_episodes, tension_colors

T = 500  # 10 s at 50 Hz
N_NODES = 9
DT = 0.02

WORLD_ENTITIES = (
    "world",
    "world/ground",
    "world/grid",
    "world/target",
    "world/vehicle",
    "world/vehicle/arms",
    "world/vehicle/rotors",
    "world/vehicle/hub",
    "world/thrust",
    "world/wind",
    "world/trail",
)
TETHER_ENTITIES = ("world/anchor", "world/tether", "world/tether/nodes")
PLOT_ENTITIES = tuple(
    f"plots/{k}"
    for k in ("position_error", "rms_error", "tension", "thrust", "tilt", "wind_speed", "action", "reward")
)
WINCH_ENTITIES = ("world/drum", "plots/paid_out_length", "plots/drum_speed", "plots/load_cells")
WINCH_STEPS = 30  # 0.6 s: paying out at 1 m/s for half of it, reeling in for the rest
TEMPORAL_ENTITIES = (
    "world/vehicle",
    "world/thrust",
    "world/wind",
    "world/trail",
    "world/tether",
    "world/tether/nodes",
    *PLOT_ENTITIES,
)


def circle_episode(T: int = T, n: int = N_NODES, *, radius: float = 1.5, phase: float = 0.0, tether: bool = True):
    """A vehicle flying a horizontal circle at 8 m, slightly rolled, on a sagging straight-ish tether."""
    rng = np.random.default_rng(1234 + int(10 * phase))
    t = np.arange(T) * DT
    w = 2 * math.pi / 5.0  # one lap in 5 s
    target = np.array([2.0, 0.0, 8.0])
    pos = target + radius * np.stack([np.cos(w * t + phase), np.sin(w * t + phase), 0.0 * t], axis=1)
    roll = 0.1 * np.sin(w * t)
    yaw = w * t
    # q = q_yaw * q_roll (scalar first)
    cy, sy, cr, sr = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    quat = np.stack([cy * cr, cy * sr, sy * sr, sy * cr], axis=1)
    ep = {
        "time": t,
        "position": pos,
        "quaternion": quat,
        "target": target,
        "thrust_vector": np.stack([2 * np.sin(w * t), 2 * np.cos(w * t), 50 + t], axis=1),
        "wind": np.stack([5 + np.sin(t), 0.5 * np.cos(t), 0 * t], axis=1),
        "position_error": pos - target,
        "rms_error": np.sqrt(np.cumsum(np.sum((pos - target) ** 2, axis=1)) / np.arange(1, T + 1)),
        "action": rng.uniform(-1, 1, (T, 3)),
        "reward": -np.linalg.norm(pos - target, axis=1),
        "tilt": np.abs(roll),
        "arm_length": 0.35,
    }
    if tether:
        s = np.linspace(0.0, 1.0, n)
        nodes = s[None, :, None] * pos[:, None, :]
        nodes[..., 2] -= 0.5 * (s * (1 - s))[None, :]  # a little sag
        ep["tether_nodes"] = nodes
        ep["element_tension"] = 100.0 + 20.0 * s[None, 1:] + 10.0 * np.sin(t)[:, None]
        ep["tether_tension"] = ep["element_tension"][:, -1].copy()
        ep["anchor_tension"] = ep["element_tension"][:, 0].copy()
    return ep


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two named tethered episodes recorded into one file (shared by the read-back tests)."""
    import rerun  # noqa: F401  (warm import, so the timing below is the recording alone)

    episodes = {"baseline": circle_episode(), "ppo_residual": circle_episode(radius=0.5, phase=1.0)}
    path = tmp_path_factory.mktemp("replay") / "compare.rrd"
    t0 = time.perf_counter()
    out = record_episodes(episodes, path)
    elapsed = time.perf_counter() - t0
    return episodes, out, elapsed


@pytest.fixture(scope="module")
def winch_recorded(tmp_path_factory):
    """One episode of a winch env (the paper's thrust, the drum paying out then reeling in),
    collected from its infos with EpisodeBuffer and recorded; the infos' winch readouts beside it."""
    import gymnasium as gym

    import tmav_gym  # noqa: F401  (registers the envs)

    env = gym.make("TetheredHover-v0", winch=True, episode_seconds=1.0)
    _, info = env.reset(seed=0)
    buf = EpisodeBuffer()
    keys = (*replay.WINCH_KEYS, "tether_tension", "anchor_tension")
    readouts = {k: [] for k in keys}

    def keep(info):
        for k in keys:
            readouts[k].append(float(info[k]))

    buf.append(info)
    keep(info)
    for k in range(WINCH_STEPS):
        action = env.unwrapped.baseline_action()
        action[3] = 0.5 if k < WINCH_STEPS // 2 else -0.5  # half the drum's 2 m/s: out, then in
        _, reward, *_, info = env.step(action)
        buf.append(info, reward=reward)
        keep(info)
    env.close()
    path = record_episodes({"winch": buf.episode()}, tmp_path_factory.mktemp("winch") / "winch.rrd")
    return {k: np.array(v) for k, v in readouts.items()}, path


def test_import_does_not_import_rerun():
    code = "import sys, tmav_gym.replay; assert 'rerun' not in sys.modules, 'rerun imported eagerly'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_missing_rerun_gives_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # makes `import rerun` raise ImportError
    with pytest.raises(ImportError, match=r"Replay needs rerun-sdk: pip install 'tmav-gym\[replay\]'"):
        record_episodes({"a": circle_episode(T=5)}, tmp_path / "x.rrd")
    with pytest.raises(ImportError, match="rerun-sdk"):
        read_recording(tmp_path / "x.rrd")


def test_record_is_fast_and_returns_path(recorded):
    _, path, elapsed = recorded
    print(f"\nrecorded 2 episodes x {T} steps x {N_NODES} nodes in {elapsed * 1e3:.0f} ms")
    assert path.is_file() and path.suffix == ".rrd"
    assert elapsed < 2.0  # ~0.1 s in practice; generous against slow CI machines


def test_entities_and_frames(recorded):
    episodes, path, _ = recorded
    summary = read_recording(path)
    assert summary["application_id"] == "tmav_gym"
    assert summary["episodes"] == ["baseline", "ppo_residual"]
    assert summary["blueprints"] == 1
    assert summary["timelines"]["sim_time"]["frames"] == T
    assert summary["timelines"]["sim_time"]["start"] == pytest.approx(0.0, abs=1e-9)
    assert summary["timelines"]["sim_time"]["end"] == pytest.approx((T - 1) * DT, abs=1e-9)
    entities = summary["entities"]
    for name in episodes:
        for sub in WORLD_ENTITIES + TETHER_ENTITIES + PLOT_ENTITIES:
            assert f"/{name}/{sub}" in entities, f"/{name}/{sub} missing"
        for sub in TEMPORAL_ENTITIES:
            info = entities[f"/{name}/{sub}"]
            assert info["rows"] == T, (sub, info)
            assert info["timelines"] == ["sim_time"]
        for sub in ("world/ground", "world/anchor", "world/vehicle/arms", "world/vehicle/rotors"):
            assert entities[f"/{name}/{sub}"]["rows"] == 0  # static only
            assert entities[f"/{name}/{sub}"]["static_rows"] >= 1


def test_logged_values_match_input(recorded):
    episodes, path, _ = recorded
    for name, ep in episodes.items():
        t, rms = read_component(path, f"{name}/plots/rms_error", "Scalars:scalars")
        assert len(rms) == T
        np.testing.assert_allclose(t, ep["time"], atol=1e-9)
        np.testing.assert_allclose(np.concatenate(rms), ep["rms_error"], rtol=1e-12)

        _, err = read_component(path, f"{name}/plots/position_error", "Scalars:scalars")
        np.testing.assert_allclose(np.stack(err), ep["position_error"], rtol=1e-12)
        _, tension = read_component(path, f"{name}/plots/tension", "Scalars:scalars")
        np.testing.assert_allclose(np.stack(tension)[:, 0], ep["tether_tension"], rtol=1e-12)
        np.testing.assert_allclose(np.stack(tension)[:, 1], ep["anchor_tension"], rtol=1e-12)
        _, tilt = read_component(path, f"{name}/plots/tilt", "Scalars:scalars")
        np.testing.assert_allclose(np.concatenate(tilt), np.degrees(ep["tilt"]), rtol=1e-12)
        _, thrust = read_component(path, f"{name}/plots/thrust", "Scalars:scalars")
        np.testing.assert_allclose(np.concatenate(thrust), np.linalg.norm(ep["thrust_vector"], axis=1), rtol=1e-12)
        _, action = read_component(path, f"{name}/plots/action", "Scalars:scalars")
        np.testing.assert_allclose(np.stack(action), ep["action"], rtol=1e-12)

        # 3D: float32 in the store
        _, nodes = read_component(path, f"{name}/world/tether/nodes", "Points3D:positions")
        for k in (0, 123, T - 1):
            np.testing.assert_allclose(nodes[k], ep["tether_nodes"][k], rtol=1e-6, atol=1e-6)
        _, strips = read_component(path, f"{name}/world/tether", "LineStrips3D:strips")
        k = 321
        assert strips[k].shape == (N_NODES - 1, 2, 3)
        np.testing.assert_allclose(strips[k][:, 0], ep["tether_nodes"][k, :-1], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(strips[k][:, 1], ep["tether_nodes"][k, 1:], rtol=1e-6, atol=1e-6)
        _, colors = read_component(path, f"{name}/world/tether", "LineStrips3D:colors")
        assert colors[k].shape == (N_NODES - 1,)  # one colour per element

        _, trans = read_component(path, f"{name}/world/vehicle", "Transform3D:translation")
        _, quat = read_component(path, f"{name}/world/vehicle", "Transform3D:quaternion")
        np.testing.assert_allclose(np.concatenate(trans), ep["position"], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(np.concatenate(quat), ep["quaternion"][:, [1, 2, 3, 0]], atol=1e-6)  # xyzw

        _, trail = read_component(path, f"{name}/world/trail", "LineStrips3D:strips")
        np.testing.assert_allclose(trail[0][0, 0], ep["position"][0], atol=1e-6)
        np.testing.assert_allclose(trail[-1][0, -1], ep["position"][-1], atol=1e-6)
        assert trail[-1].shape[1] <= 201

        _, arms = read_component(path, f"{name}/world/vehicle/arms", "LineStrips3D:strips")
        tips = arms[0][:, 1]
        assert tips.shape == (8, 3)
        np.testing.assert_allclose(np.linalg.norm(tips, axis=1), 0.35, rtol=1e-6)
        angles = np.degrees(np.arctan2(tips[:, 1], tips[:, 0])) % 360
        np.testing.assert_allclose(angles, np.arange(8) * 45.0, atol=1e-4)


def test_free_flight_episode(tmp_path):
    free = circle_episode(tether=False)
    also_free = {**circle_episode(tether=False), "tether_nodes": None}
    path = record_episodes({"free": free, "free_none": also_free}, tmp_path / "free.rrd")
    summary = read_recording(path)
    assert summary["timelines"]["sim_time"]["frames"] == T
    for name in ("free", "free_none"):
        for sub in WORLD_ENTITIES:
            assert f"/{name}/{sub}" in summary["entities"]
        for sub in TETHER_ENTITIES + ("plots/tension",):
            assert f"/{name}/{sub}" not in summary["entities"]
        assert summary["entities"][f"/{name}/world/vehicle"]["rows"] == T


def test_winch_episode_has_the_drum_and_the_winch_plots(winch_recorded):
    _, path = winch_recorded
    summary = read_recording(path)
    entities = summary["entities"]
    frames = WINCH_STEPS + 1  # the reset and every step
    assert summary["timelines"]["sim_time"]["frames"] == frames
    for sub in WORLD_ENTITIES + TETHER_ENTITIES + WINCH_ENTITIES + ("plots/tension",):
        assert f"/winch/{sub}" in entities, f"/winch/{sub} missing"
    for sub in WINCH_ENTITIES:
        assert entities[f"/winch/{sub}"]["rows"] == frames, sub
    drum = entities["/winch/world/drum"]
    assert drum["static_rows"] >= 1  # the cylinder's geometry, once
    assert {"Cylinders3D:radii", "Cylinders3D:colors", "Cylinders3D:labels"} <= set(drum["components"])
    _, centers = read_component(path, "winch/world/drum", "Cylinders3D:centers")
    np.testing.assert_allclose(centers[0].reshape(3), 0.0, atol=1e-9)  # at the anchor


def test_winch_series_match_the_infos(winch_recorded):
    readouts, path = winch_recorded
    length = readouts["paid_out_length"]
    rate = readouts["paid_out_rate"]
    assert length.max() > length[0] + 0.1 and rate.min() < 0.0 < rate.max()  # out, then in: not a flat line
    t, series = read_component(path, "winch/plots/paid_out_length", "Scalars:scalars")
    np.testing.assert_allclose(t, np.arange(WINCH_STEPS + 1) * DT, atol=1e-9)
    np.testing.assert_allclose(np.concatenate(series), length, rtol=1e-12)
    _, speed = read_component(path, "winch/plots/drum_speed", "Scalars:scalars")
    np.testing.assert_allclose(np.stack(speed), np.stack([readouts["paid_out_rate"], readouts["drum_command"]], 1),
                               rtol=1e-12, atol=1e-12)
    _, cells = read_component(path, "winch/plots/load_cells", "Scalars:scalars")
    np.testing.assert_allclose(np.stack(cells), np.stack([readouts["tether_tension"], readouts["drum_tension"]], 1),
                               rtol=1e-12, atol=1e-12)
    # the drum's colour is its load cell on the tether's ramp (red end: the largest tension recorded)
    t_max = max(readouts[k].max() for k in ("tether_tension", "anchor_tension", "drum_tension"))
    want = tension_colors(readouts["drum_tension"], t_max).astype(np.uint32)
    _, colors = read_component(path, "winch/world/drum", "Cylinders3D:colors")
    rgba = np.concatenate(colors).astype(np.uint32)
    np.testing.assert_array_equal(np.stack([rgba >> 24, (rgba >> 16) & 255, (rgba >> 8) & 255], axis=1), want)


def test_no_winch_entities_without_the_winch_keys(recorded, tmp_path):
    _, path, _ = recorded
    free = record_episodes({"free": circle_episode(T=20, tether=False)}, tmp_path / "free.rrd")
    for p in (path, free):
        summary = read_recording(p)
        for name in summary["episodes"]:
            for sub in WINCH_ENTITIES:
                assert f"/{name}/{sub}" not in summary["entities"], (p.name, sub)


def test_winch_keys_are_each_optional(tmp_path):
    """Any winch entry makes the drum; each plot appears with the entries it shows."""
    ep = circle_episode(T=20)
    ep["paid_out_length"] = np.linspace(10.0, 11.0, 20)
    summary = read_recording(record_episodes({"w": ep}, tmp_path / "w.rrd"))
    for sub in ("world/drum", "plots/paid_out_length"):
        assert f"/w/{sub}" in summary["entities"]
    for sub in ("plots/drum_speed", "plots/load_cells"):
        assert f"/w/{sub}" not in summary["entities"]


def test_tmav_replay_keeps_a_winch_policys_readouts(tmp_path):
    """``tmav replay`` of a winch policy (agents/replay.py) passes the winch's keys on: its file has the drum."""
    from agents.replay import play

    played = play("paper+length", wind="paper-5", seconds=0.2)
    ep = played.episode
    for key in replay.WINCH_KEYS:
        assert ep[key].shape == (played.n_steps + 1,), key
    assert np.all(np.isfinite(ep["element_tension"]))
    summary = read_recording(record_episodes({"winch": ep}, tmp_path / "cli.rrd"))
    for sub in WINCH_ENTITIES:
        assert f"/winch/{sub}" in summary["entities"], sub


def test_minimal_episode_and_derived_entries(tmp_path):
    """Only time and position (plus a target): the rest is optional; position error is derived."""
    ep = circle_episode(T=50)
    minimal = {"time": ep["time"], "position": ep["position"], "target": ep["target"]}
    path = record_episodes({"m": minimal}, tmp_path / "min.rrd")
    summary = read_recording(path)
    assert "/m/plots/position_error" in summary["entities"]
    assert "/m/plots/tilt" not in summary["entities"]  # no attitude given
    _, err = read_component(path, "m/plots/position_error", "Scalars:scalars")
    np.testing.assert_allclose(np.stack(err), ep["position"] - ep["target"], rtol=1e-12)


def test_episode_buffer_roundtrip(tmp_path):
    ep = circle_episode(T=40)
    buf = EpisodeBuffer()
    reset_info = {k: (v[0] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == 40 else v) for k, v in ep.items()}
    reset_info.pop("action")
    reset_info.pop("reward")
    buf.append(reset_info)  # the reset step: no action, no reward
    for k in range(1, 40):
        info = {key: (v[k] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == 40 else v) for key, v in ep.items()}
        action, reward = info.pop("action"), info.pop("reward")
        info["position"] = info["position"].copy()
        buf.append(info, action=action, reward=reward)
        info["position"][:] = -99.0  # the env reusing its buffer must not change what was collected
    out = buf.episode()
    assert len(buf) == 40
    for key in ("time", "position", "quaternion", "tether_nodes", "element_tension", "rms_error", "tilt", "wind"):
        np.testing.assert_array_equal(out[key], ep[key], err_msg=key)
    np.testing.assert_array_equal(out["target"], ep["target"])  # constant target collapses to (3,)
    assert out["arm_length"] == 0.35
    assert np.all(np.isnan(out["action"][0])) and np.isnan(out["reward"][0])
    np.testing.assert_array_equal(out["action"][1:], ep["action"][1:])
    np.testing.assert_array_equal(out["reward"][1:], ep["reward"][1:])

    path = record_episodes({"buffered": out}, tmp_path / "buf.rrd")
    assert read_recording(path)["timelines"]["sim_time"]["frames"] == 40


def test_episode_buffer_errors_and_dt():
    buf = EpisodeBuffer()
    with pytest.raises(KeyError, match="time"):
        buf.append({"position": [0, 0, 1]})
    with pytest.raises(ValueError, match="no steps"):
        buf.episode()
    with pytest.raises(TypeError):
        buf.append([1, 2, 3])
    buf = EpisodeBuffer(dt=0.02)
    for _ in range(3):
        buf.append({"position": [0.0, 0.0, 1.0]})
    np.testing.assert_allclose(buf.episode()["time"], [0.0, 0.02, 0.04])
    buf.append({"position": [0.0, 1.0]})
    with pytest.raises(ValueError, match="changes shape"):
        buf.episode()


def test_bad_inputs_raise_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no recording"):
        read_recording(tmp_path / "missing.rrd")
    with pytest.raises(FileNotFoundError):
        read_component(tmp_path / "missing.rrd", "a/plots/reward", "Scalars:scalars")
    garbage = tmp_path / "garbage.rrd"
    garbage.write_bytes(b"this is not an rrd file" * 10)
    with pytest.raises(ValueError, match="not a readable .rrd|could not be decoded"):
        read_recording(garbage)

    ep = circle_episode(T=20)
    with pytest.raises(ValueError, match="empty"):
        record_episodes({}, tmp_path / "x.rrd")
    with pytest.raises(TypeError):
        record_episodes([ep], tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="entity-path"):
        record_episodes({"a/b": ep}, tmp_path / "x.rrd")
    with pytest.raises(ValueError, match=r"'position' has shape \(20, 2\)"):
        record_episodes({"a": {**ep, "position": ep["position"][:, :2]}}, tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="'tether_nodes' has shape"):
        record_episodes({"a": {**ep, "tether_nodes": ep["tether_nodes"][:-1]}}, tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="strictly increasing"):
        record_episodes({"a": {**ep, "time": ep["time"][::-1]}}, tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="no 'time'"):
        record_episodes({"a": {k: v for k, v in ep.items() if k != "time"}}, tmp_path / "x.rrd")
    with pytest.raises(IsADirectoryError):
        record_episodes({"a": ep}, tmp_path)
    assert not (tmp_path / "x.rrd").exists()  # validation happens before anything is written

    path = record_episodes({"a": ep}, tmp_path / "ok.rrd")
    with pytest.raises(KeyError, match="no component"):
        read_component(path, "a/plots/reward", "Points3D:positions")


def test_spawn_without_viewer_binary(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(replay.shutil, "which", lambda name: None)
    monkeypatch.setattr(replay.sys, "executable", str(tmp_path / "bin" / "python"))
    path = record_episodes({"a": circle_episode(T=20)}, tmp_path / "s.rrd", spawn=True)
    assert path.is_file()
    assert "open the file later with: rerun" in capsys.readouterr().out


def test_spawn_starts_viewer_on_file(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(replay.shutil, "which", lambda name: "/opt/bin/rerun")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(replay.subprocess, "Popen", lambda args, **kw: calls.append(args))
    path = record_episodes({"a": circle_episode(T=20)}, tmp_path / "s.rrd", spawn=True)
    assert calls == [["/opt/bin/rerun", str(path)]]


def test_tension_colors_ramp():
    c = tension_colors(np.array([0.0, 50.0, 100.0, np.nan, 1e9]), 100.0)
    assert c.dtype == np.uint8 and c.shape == (5, 3)
    assert c[0, 2] > c[0, 0]  # low: blue
    assert c[2, 0] > c[2, 2]  # high: red
    np.testing.assert_array_equal(c[1], [221, 221, 221])
    np.testing.assert_array_equal(c[3], c[1])  # NaN: neutral
    np.testing.assert_array_equal(c[4], c[2])  # clipped
