"""The operator's live view (``--live-view``): a page on the loopback address with the wrist camera's newest
image and the step, fetched here over HTTP as a browser would, on the simulated workcell's env."""

from __future__ import annotations

import urllib.error
import urllib.request
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from cfpred.gvf import load as load_gvf
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.wrappers import make_online_env
from cfpred.robot.live_view import ZOOM, LiveView, png_bytes
from tests.configs import small_run
from tests.robot.classifiers import taught_target_and_pair


def _get(url: str) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=5) as response:
        return response.status, response.read()


def test_the_page_serves_the_newest_image_and_its_caption_until_closed() -> None:
    view = LiveView(0)
    assert view.url.startswith("http://127.0.0.1:")
    status, page = _get(view.url)
    assert status == 200 and b"cfpred live view" in page
    assert _get(view.url + "frame.png")[0] == 204  # nothing shown yet
    image = np.random.default_rng(0).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    view.show(image, "episode 1, step 0")
    status, png = _get(view.url + "frame.png?123")
    np.testing.assert_array_equal(iio.imread(png), image.repeat(ZOOM, axis=0).repeat(ZOOM, axis=1))
    assert _get(view.url + "caption") == (200, b"episode 1, step 0")
    with pytest.raises(urllib.error.HTTPError, match="404"):
        _get(view.url + "elsewhere")
    port = view.port
    view.close()
    view.close()
    with pytest.raises(urllib.error.URLError):
        _get(view.url)
    LiveView(port).close()  # the port is free again


def test_a_port_in_use_and_a_wrong_image_are_refused() -> None:
    view = LiveView(0)
    with pytest.raises(ValueError, match=f"cannot listen on 127.0.0.1:{view.port}: .*another program holds"):
        LiveView(view.port)
    view.close()
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8"):
        png_bytes(np.zeros((8, 8), np.uint8))


def test_a_robot_runs_env_shows_each_step_and_closes_the_page_with_it(tmp_path: Path, tiny_gvf_dir: Path) -> None:
    target, classifiers = taught_target_and_pair(tmp_path, bias=-5.0)
    robot = {"robot": "simulated", "target": str(target), "success_classifiers": str(classifiers)}
    env = make_online_env(small_run(gvf=str(tiny_gvf_dir), live_view=0, **robot), load_gvf(tiny_gvf_dir))
    view = env.get_wrapper_attr("view")
    env.reset(seed=0)
    for _ in range(2):
        env.step(np.zeros(7, np.float32))
    caption = _get(view.url + "caption")[1].decode()
    assert caption.startswith("episode 1, step 2\nexternal torques (Nm): ")
    image = env.get_wrapper_attr("last_observation")["image"]
    np.testing.assert_array_equal(iio.imread(_get(view.url + "frame.png")[1])[::ZOOM, ::ZOOM], image)
    env.close()
    with pytest.raises(urllib.error.URLError):
        _get(view.url)
    with pytest.raises(ValueError, match="robot run's page"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), live_view=0)
