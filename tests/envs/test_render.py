"""Rendering: rgb_array frames of the single, batched and SB3 envs (and the video recorders over
them), the live Rerun view of human mode written headless to a file, the ground winch's drum and
inset in both, and nothing imported when off."""

import subprocess
import sys

import numpy as np
import pytest

import gymnasium as gym
from tmav_gym import replay
from tmav_gym.envs import TetheredHoverSB3VecEnv, TetheredHoverVectorEnv
from tmav_gym.physics.params import P_EA
from tmav_gym.render import RERUN_SAVE, element_tension, has_winch, make_renderer

SHORT = dict(episode_seconds=0.5, wind="paper-9")  # 25 steps
PUSH = np.array([1.0, 0.0, 0.5])  # full tilt toward +X, a little more thrust: the vehicle moves


def test_frames_change_as_the_vehicle_moves(warm):
    env = gym.make("TetheredHover-v0", render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (480, 480, 3) and first.dtype == np.uint8
    assert np.array_equal(env.render(), first)  # the same info, the same frame
    for _ in range(20):
        *_, info = env.step(PUSH)
    moved = env.render()
    changed = np.any(moved != first, axis=2)
    assert changed.sum() > 500
    env.close()


def test_tether_pixels_have_their_element_tension_colour(warm):
    """At each element's midpoint the frame shows the ramp colour of that element's axial force;
    along the hanging tether of a reset those colours differ (so a blank frame cannot pass)."""
    env = gym.make("TetheredHover-v0", **SHORT)
    _, info = env.reset(seed=0)
    s = env.unwrapped.settings
    r = make_renderer("rgb_array", s, 480, 480)
    frame = r(info)
    nodes = info["tether_nodes"]
    tension = element_tension(nodes, s.p)
    expected = replay.tension_colors(tension, r.scene.tension_max).astype(int)
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    # elements clear of the vehicle (drawn enlarged) and of the anchor's marker
    clear = (np.linalg.norm(mid - info["position"], axis=1) > 2.0) & (np.linalg.norm(mid, axis=1) > 1.0)
    assert clear.sum() >= 4
    for (col, row), want in zip(r.camera(mid[clear]), expected[clear]):
        assert np.abs(frame[int(row), int(col)].astype(int) - want).max() <= 6
    assert np.abs(expected[clear][0] - expected[clear][-1]).max() > 15
    # and a taut tether is red: every element stretched to the vehicle's weight
    stretched = s.cfg.tether.length * (1.0 + r.scene.tension_max / s.p[P_EA])  # m, strain T / EA in every element
    taut = dict(info, tether_nodes=np.linspace(0.0, 1.0, nodes.shape[0])[:, None] * np.array([0.0, 0.0, stretched]))
    taut["position"] = taut["tether_nodes"][-1]
    frame = r(taut)
    col, row = r.camera(0.5 * (taut["tether_nodes"][2] + taut["tether_nodes"][3]))[0]
    red = replay.tension_colors(np.array([r.scene.tension_max]), r.scene.tension_max)[0].astype(int)
    assert np.abs(frame[int(row), int(col)].astype(int) - red).max() <= 6
    r.close()


def test_free_flight_frames(warm):
    env = gym.make("FreeHover-v0", render_mode="rgb_array", width=320, height=240, **SHORT)
    _, info = env.reset(seed=1)
    assert info["tether_nodes"].shape == (0, 3)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    for _ in range(15):
        env.step(PUSH)
    assert np.any(env.render() != first, axis=2).sum() > 200
    env.close()


def _video_frames(path):
    import imageio.v2 as imageio

    reader = imageio.get_reader(str(path), "ffmpeg")
    frames = [f for f in reader]
    reader.close()
    return frames


def test_record_video_of_one_episode(warm, tmp_path):
    env = gym.wrappers.RecordVideo(gym.make("TetheredHover-v0", render_mode="rgb_array", **SHORT),
                                   video_folder=str(tmp_path / "videos"), episode_trigger=lambda k: True, disable_logger=True)
    env.reset(seed=0)
    steps = 0
    done = False
    while not done:
        *_, terminated, truncated, _ = env.step(env.unwrapped.baseline_action())
        steps += 1
        done = terminated or truncated
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    frames = _video_frames(video)
    assert len(frames) == steps + 1  # the reset's frame and one per step
    assert frames[0].shape == (480, 480, 3)


def test_sb3_make_vec_env_renders(warm):
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("TetheredHover-v0", n_envs=2, env_kwargs=SHORT)
    assert venv.render_mode == "rgb_array"
    venv.reset()
    venv.step(np.zeros((2, 3)))
    images = venv.get_images()
    assert len(images) == 2 and all(im.shape == (480, 480, 3) for im in images)
    venv.close()


def test_sb3_vec_video_recorder(warm, tmp_path):
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = TetheredHoverSB3VecEnv(num_envs=2, render_mode="rgb_array", width=160, height=120, **SHORT)
    venv = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda k: k == 0, video_length=10)
    venv.reset()
    for _ in range(12):
        venv.step(np.zeros((2, 3)))
    venv.close()
    (video,) = tmp_path.glob("*.mp4")
    frames = _video_frames(video)
    assert len(frames) == 11
    assert frames[0].shape == (2 * 120, 160, 3)  # SB3 tiles the two envs' frames one above the other


def test_vector_env_renders_one_frame_per_env(warm):
    venv = TetheredHoverVectorEnv(num_envs=3, render_mode="rgb_array", width=160, height=160, **SHORT)
    venv.reset(seed=0)
    venv.step(np.stack([PUSH, -PUSH, np.zeros(3)]))
    frames = venv.render()
    assert len(frames) == 3 and all(f.shape == (160, 160, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])
    venv.close()


def test_check_env_passes(warm, tmp_path, monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.setenv(RERUN_SAVE, str(tmp_path / "check.rrd"))  # check_env makes the env in human mode too
    check_env(gym.make("TetheredHover-v0", render_mode="rgb_array", **SHORT).unwrapped)


def test_human_mode_writes_the_scene_to_a_recording(warm, tmp_path, monkeypatch):
    path = tmp_path / "live.rrd"
    monkeypatch.setenv(RERUN_SAVE, str(path))
    env = gym.make("TetheredHover-v0", render_mode="human", **SHORT)
    _, info = env.reset(seed=0)
    assert env.render() is None
    for _ in range(5):
        *_, info = env.step(env.unwrapped.baseline_action())
    env.close()

    rec = replay.read_recording(path)
    assert rec["episodes"] == ["env"]
    assert rec["timelines"]["frame"]["frames"] == 7  # the reset, the explicit render() and 5 steps
    assert rec["timelines"]["sim_time"]["end"] == pytest.approx(5 * 0.02)
    for entity in ("vehicle", "tether", "tether/nodes", "thrust", "wind"):
        assert rec["entities"][f"/env/world/{entity}"]["rows"] == 7
    for entity in ("ground", "anchor", "target", "vehicle/arms", "vehicle/rotors"):
        assert rec["entities"][f"/env/world/{entity}"]["static_rows"] >= 1
    _, translation = replay.read_component(path, "env/world/vehicle", "Transform3D:translation")
    np.testing.assert_allclose(translation[-1].reshape(3), info["position"], rtol=1e-6)
    _, colors = replay.read_component(path, "env/world/tether", "LineStrips3D:colors")
    s = env.unwrapped.settings
    want = replay.tension_colors(element_tension(info["tether_nodes"], s.p), s.cfg.vehicle.mass * s.cfg.vehicle.gravity)
    rgba = colors[-1].astype(np.uint32)
    np.testing.assert_array_equal(np.stack([rgba >> 24, (rgba >> 16) & 255, (rgba >> 8) & 255], axis=1), want)


def test_human_mode_without_a_display_says_how_to_fix(warm, monkeypatch):
    monkeypatch.delenv(RERUN_SAVE, raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("TetheredHover-v0", render_mode="human", **SHORT)
    with pytest.raises(RuntimeError, match=f"needs a display.*{RERUN_SAVE}=") as err:
        env.reset(seed=0)
    assert "\n" not in str(err.value)
    monkeypatch.setattr(replay, "viewer_executable", lambda: None)
    with pytest.raises(RuntimeError, match=f"no 'rerun' executable.*{RERUN_SAVE}="):
        env.reset(seed=0)


@pytest.fixture(scope="module")
def winch_run():
    """A winch env in rgb_array mode after 20 steps of the paper's thrust with the drum paying out:
    (env, the last info, its frame)."""
    env = gym.make("TetheredHover-v0", winch=True, render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    for _ in range(20):
        action = env.unwrapped.baseline_action()
        action[3] = 0.5  # 1 m/s out
        *_, info = env.step(action)
    yield env, info, env.render()
    env.close()


def _without_winch(info):
    return {k: v for k, v in info.items() if k not in replay.WINCH_KEYS}


def test_winch_frame_shows_the_drum_and_the_inset(winch_run):
    env, info, frame = winch_run
    assert has_winch(info) and not has_winch(_without_winch(info))
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    s = env.unwrapped.settings
    r = make_renderer("rgb_array", s, 480, 480)
    np.testing.assert_array_equal(r(info), frame)
    plain = r(_without_winch(info))
    # without the winch's keys the frame is the one a renderer that never saw them draws
    np.testing.assert_array_equal(plain, make_renderer("rgb_array", s, 480, 480)(_without_winch(info)))
    changed = np.any(frame != plain, axis=2)
    (col, row), = r.camera(np.zeros(3))  # the anchor
    near_anchor = changed[int(row) - 25:int(row) + 25, int(col) - 25:int(col) + 25]
    assert near_anchor.sum() > 300  # the drum
    assert changed[380:, :170].sum() > 1000  # the inset, bottom left
    assert not changed[:60].any()  # the text line at the top is the same

    # the drum's colour is its load cell on the tether's ramp: red at the vehicle's weight
    t_max = r.scene.tension_max
    low, high = r(dict(info, drum_tension=0.0)), r(dict(info, drum_tension=t_max))
    red = replay.tension_colors(np.array([t_max]), t_max)[0].astype(int)
    patch = high[int(row) - 25:int(row) + 25, int(col) - 25:int(col) + 25].astype(int)
    drum = np.any(patch != low[int(row) - 25:int(row) + 25, int(col) - 25:int(col) + 25], axis=2)
    is_red = np.abs(patch - red).max(axis=2) <= 6
    is_face = np.abs(patch - 0.8 * red).max(axis=2) <= 6  # its near end face, a little darker
    assert (drum & (is_red | is_face)).sum() > 0.6 * drum.sum() > 100
    r.close()


def test_winch_tether_is_stretched_against_the_paid_out_length(winch_run):
    """The element colours follow the drum: rest length paid_out_length / (n - 1), not the config's."""
    env, info, _ = winch_run
    s = env.unwrapped.settings
    nodes = info["tether_nodes"]
    assert abs(float(info["paid_out_length"]) - s.cfg.tether.length) > 0.2  # the two lengths differ here
    r = make_renderer("rgb_array", s, 160, 160)
    _, tension = r.scene.nodes_and_tension(info)
    r.close()
    np.testing.assert_array_equal(tension, element_tension(nodes, s.p, float(info["paid_out_length"])))
    assert not np.allclose(tension, element_tension(nodes, s.p))


def test_human_mode_shows_the_drum(warm, tmp_path, monkeypatch):
    path = tmp_path / "winch.rrd"
    monkeypatch.setenv(RERUN_SAVE, str(path))
    env = gym.make("TetheredHover-v0", winch=True, render_mode="human", **SHORT)
    env.reset(seed=0)
    for _ in range(3):
        *_, info = env.step(env.unwrapped.baseline_action())
    env.close()
    rec = replay.read_recording(path)
    assert rec["entities"]["/env/world/drum"]["rows"] == 4  # the reset and 3 steps
    assert rec["entities"]["/env/world/drum"]["static_rows"] >= 1
    _, colors = replay.read_component(path, "env/world/drum", "Cylinders3D:colors")
    s = env.unwrapped.settings
    want = replay.tension_colors(np.array([info["drum_tension"]]), s.cfg.vehicle.mass * s.cfg.vehicle.gravity)[0]
    rgba = int(colors[-1][0])
    assert [rgba >> 24, (rgba >> 16) & 255, (rgba >> 8) & 255] == want.tolist()


def test_no_drum_without_the_winch(warm, tmp_path, monkeypatch):
    path = tmp_path / "plain.rrd"
    monkeypatch.setenv(RERUN_SAVE, str(path))
    env = gym.make("TetheredHover-v0", render_mode="human", **SHORT)
    env.reset(seed=0)
    env.step(env.unwrapped.baseline_action())
    env.close()
    assert "/env/world/drum" not in replay.read_recording(path)["entities"]


def test_nothing_imported_without_a_render_mode():
    code = ("import sys, gymnasium as gym, numpy as np, tmav_gym\n"
            "env = gym.make('TetheredHover-v0', episode_seconds=0.1)\n"
            "env.reset(seed=0); env.step(np.zeros(3)); env.close()\n"
            "loaded = [m for m in ('matplotlib', 'rerun', 'tmav_gym.render') if m in sys.modules]\n"
            "assert not loaded, loaded\n")
    subprocess.run([sys.executable, "-c", code], check=True)
