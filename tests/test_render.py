"""Frames from env.render() and the Renderer, and episode videos."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from risknav.agents.baselines import make_baseline
from risknav.config import ConfigError
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.env.render import Renderer
from risknav.evaluation.video import render_episode


def _env() -> CrowdNavEnv:
    return CrowdNavEnv(scenario="crossing-20", perception="oracle", k=4, render_mode="rgb_array")


def test_render_returns_rgb_frames_that_change() -> None:
    env = _env()
    policy = make_baseline("cp-avoid")
    obs, _ = env.reset(seed=0)
    first = env.render()
    assert first is not None
    assert first.shape == (480, 480, 3) and first.dtype == np.uint8
    for _ in range(25):
        obs, *_ = env.step(policy.act(obs))
    later = env.render()
    assert later is not None and not np.array_equal(first, later)
    # the goal is drawn as a green star and the robot in cyan: both colours appear
    r, g, b = (later[..., i].astype(int) for i in range(3))
    assert ((g > 100) & (r < 80) & (b < 80)).sum() > 20
    assert ((g > 150) & (b > 150) & (r < 100)).sum() > 20
    env.close()


def test_no_render_mode_gives_none() -> None:
    env = CrowdNavEnv(scenario="crossing-20", perception="oracle")
    env.reset(seed=0)
    assert env.render() is None


def test_renderer_is_fast_and_reusable() -> None:
    env = _env()
    env.reset(seed=1)
    renderer = Renderer()
    renderer.draw(env)
    t0 = time.perf_counter()
    for _ in range(5):
        env.step(np.array([0.0, 0.1], np.float32))
        frame = renderer.draw(env)
    per_frame = (time.perf_counter() - t0) / 5
    assert frame.shape == (480, 480, 3)
    assert per_frame < 0.25  # about 20 ms here; a loose bound for slow CI machines
    renderer.close()


def test_render_episode_writes_a_gif(tmp_path: Path) -> None:
    out = tmp_path / "episode.gif"
    r = render_episode("baseline:cp-avoid", "crossing-20", 1_000_000, out, max_steps=6, fps=5)
    assert r["frames"] == 7 and r["steps"] == 6 and r["outcome"] == "timeout"
    with Image.open(out) as im:
        assert im.n_frames == 7
        assert im.size == (480, 480)
        assert im.info["duration"] == 200
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left behind


def test_render_episode_writes_an_mp4(tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "episode.mp4"
    r = render_episode("baseline:go-to-goal", "crossing-20", 1_000_000, out, max_steps=4)
    assert r["frames"] == 5
    assert out.stat().st_size > 1000


def test_render_episode_bad_paths(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"\.gif or \.mp4"):
        render_episode("baseline:go-to-goal", "crossing-20", 0, tmp_path / "x.avi")
    with pytest.raises(ConfigError, match="does not exist"):
        render_episode("baseline:go-to-goal", "crossing-20", 0, tmp_path / "missing" / "x.gif")
