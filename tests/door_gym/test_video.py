"""Video recording of a door_gym env with gymnasium's RecordVideo (the "video" extra: moviepy),
headless (MUJOCO_GL=egl, set by door_gym and tests/conftest.py)."""

import gymnasium as gym
import numpy as np
import pytest

import door_gym

STEPS = 10


def _make(**kwargs):
    return gym.make(door_gym.FAMILY_TO_ID["drawer"], max_episode_steps=STEPS, **kwargs)


def _rollout(env, seed=0):
    """Observations of one episode under a fixed sequence of random actions."""
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    while True:
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape).astype(np.float32))
        out.append(obs)
        if terminated or truncated:
            return out


def test_record_video_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy")
    imageio = pytest.importorskip("imageio")  # a moviepy dependency
    from gymnasium.wrappers import RecordVideo

    folder = tmp_path / "videos"  # absent: RecordVideo creates it (and warns about an existing one)
    env = RecordVideo(_make(render_mode="rgb_array", width=160, height=120), str(folder),
                      episode_trigger=lambda ep: True, name_prefix="drawer")
    fps = env.unwrapped.metadata["render_fps"]  # round(1 / control_dt)
    recorded = _rollout(env)
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert [v.name for v in videos] == ["drawer-episode-0.mp4"]
    assert videos[0].stat().st_size > 1000
    reader = imageio.get_reader(str(videos[0]), "ffmpeg")
    try:
        assert reader.get_meta_data()["fps"] == pytest.approx(fps)
        frames = [f for f in reader]
    finally:
        reader.close()
    # reset + one frame per step; moviepy 1.0.3 may repeat the last frame (float rounding of the duration)
    assert len(frames) in (len(recorded), len(recorded) + 1)
    assert frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8
    assert np.ptp(frames[0]) > 0  # not a blank image

    # Rendering only reads the simulation: the same episode without rendering is identical.
    plain = _make()
    for a, b in zip(_rollout(plain), recorded, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    plain.close()
