"""``simulate image`` and ``image`` together: the issue's acceptance on the sphere scene.

The scene is the default target (a sphere before a back wall) seen by 300 channels at
0.6 mm, SNR 3 dB, 3 frames of 100 ns at 40 GS/s (a shorter capture than the default
2 us at 128 GS/s, for the test's time).  Here the simulator is what gives the truth of
the imaging analysis; the geometry of truth.json is itself checked against the analytic
sphere, stairs and plate below.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from randlidar_cli.api.image import image
from randlidar_cli.simulator.image_scene import (
    ImageScene,
    channel_truth,
    run_image_scene,
    spot_offsets,
)
from randlidar_cli.simulator.modes import grid_positions
from randlidar_cli.simulator.scenes import SceneConfig

PITCH = 0.6e-3


def _scene(target="sphere", channels=300, **kw):
    base = SceneConfig("image", seed=kw.pop("seed", 1), sample_rate_hz=40e9,
                       duration_s=300e-9, snr_db=(3.0,), channels=channels)
    return ImageScene(base, target, **kw)


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sphere")
    truth = run_image_scene(_scene(), folder)
    return folder, truth


def test_sphere_scene_depth_and_mask(sphere):
    folder, truth = sphere
    assert json.loads((folder / "truth.json").read_text())["channels"] == truth["channels"]
    res = image([folder / "image.bin"], folder / "layout.csv", window=100e-9).details
    channels = truth["channels"]
    on = np.array([c["on_target"] for c in channels])
    assert 150 < on.sum() < 300 and not any(c["ambiguous"] for c in channels)
    det = res.stats["detected"]
    match = np.mean(det == on)
    assert match >= 0.98, match
    depth = np.array([np.nan if c["depth_m"] is None else c["depth_m"] for c in channels])
    err = res.stats["distance_m"][det & on] - depth[det & on]
    rms = float(np.sqrt(np.mean(err ** 2)))
    assert rms <= 2e-3, rms
    # the depth image carries the shown channels' distances at the layout's pixels, NaN
    # elsewhere
    img = res.depth()
    grid = res.grid
    shown = res.stats["shown"]
    assert not (shown & ~det).any()
    np.testing.assert_array_equal(img[grid.iy[shown], grid.ix[shown]],
                                  res.stats["distance_m"][shown])
    assert np.isnan(img[grid.iy[~shown], grid.ix[~shown]]).all()
    # spots on the sphere's rim also see the wall: flagged as mixed echoes at the wall
    mixed = np.array([c["mixed"] for c in channels])
    flag = res.stats["second_target"]
    assert mixed.sum() >= 4
    assert (flag & mixed).sum() >= 0.75 * mixed.sum() and (flag & ~mixed).sum() <= 3
    second = res.stats["second_distance_m"][flag & mixed]
    assert np.all(np.abs(second - 0.32) < 0.01)


def test_truth_geometry_is_the_analytic_shape():
    positions = grid_positions(300, PITCH)
    centre = int(np.argmin(np.hypot(*positions.T)))
    spot = spot_offsets(0.25 * PITCH)
    sphere = channel_truth(_scene(), positions)
    rim = max(c["portions"][-1]["distance_m"] for c in sphere if c["mixed"])
    assert rim == pytest.approx(0.32)
    a = None
    for c in sphere:   # a channel wholly on the sphere: the mean of the analytic surface
        if len(c["portions"]) == 1 and c["portions"][0]["surface"] == "sphere":
            if a is None:
                from randlidar_cli.simulator.image_scene import sphere_radius

                a = sphere_radius(PITCH, float(np.max(np.hypot(*positions.T))), 0.25)
            r2 = (c["x_m"] + spot[:, 0]) ** 2 + (c["y_m"] + spot[:, 1]) ** 2
            assert c["depth_m"] == pytest.approx(np.mean(0.22 + a - np.sqrt(a * a - r2)),
                                                 abs=1e-12)
    assert sphere[centre]["depth_m"] == pytest.approx(0.22, abs=2e-5)
    steps = channel_truth(_scene("steps"), positions)
    levels = {round(c["depth_m"], 9) for c in steps if c["on_target"]}
    assert levels == {0.20, 0.26, 0.32}
    for c in steps:          # depth rises with x in three stairs; no spot straddles
        assert len(c["portions"]) <= 1
    plate = channel_truth(_scene("plate"), positions)
    for c in plate:
        if c["on_target"]:   # the plane 0.25 + 4 mm x/p + 2 mm y/p (mean over a symmetric spot)
            assert c["depth_m"] == pytest.approx(0.25 + 0.004 * c["x_m"] / PITCH
                                                 + 0.002 * c["y_m"] / PITCH, abs=1e-12)


def test_simulate_image_command_refuses_existing(tmp_path, run_cli):
    (tmp_path / "layout.csv").write_text("mine")
    res = run_cli("simulate", "image", "-o", tmp_path, "--channels", 16, "--duration",
                  "50ns")
    assert res.exit_code == 1 and "exists already" in str(res.exception)
    assert (tmp_path / "layout.csv").read_text() == "mine"
