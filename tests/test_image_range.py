"""``image`` and ``range`` agree exactly on every channel (one definition per quantity).

Each channel of ``randlidar image`` is a signal/reference pair; ``randlidar range`` on
that pair over the same windows must print the same per-channel figures, bit for bit:
distance, lag and FWHM (means over the detected windows), precision, mean PSL, the
detection rule, the detected windows and the detection probability within
``--tolerance``.  Both commands are run as a user runs them (``--json``), on captures our
simulator writes (``simulate image``, ``simulate parallel``) and on pairs built from a
real oscilloscope record (a channel against a delayed copy of itself, plus another real
channel as noise).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.cli import cli
from randlidar_cli.waveform import Waveform

#: range's per-pair figures that image prints per channel (same names, same values)
SHARED = ("distance_m", "lag_s", "fwhm_s", "detected", "mean_psl_db", "detected_windows",
          "precision_m", "detection_probability")

REAL = Path("/work/shared/real_captures")
if not REAL.is_dir():
    REAL = Path(__file__).resolve().parents[2] / "shared" / "real_captures"


def _run(args: list) -> str:
    from click.testing import CliRunner

    res = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res.stdout


def _json_lines(args: list) -> list[dict]:
    return [json.loads(line) for line in _run(args).splitlines()]


def _layout(folder: Path, pairs: list[tuple[str, str]]) -> Path:
    rows = [f"{s}:{r},{0.6e-3 * k},0" for k, (s, r) in enumerate(pairs)]
    path = folder / "pairs.csv"
    path.write_text("channel,x_m,y_m\n" + "\n".join(rows) + "\n")
    return path


def assert_agree(capture: Path, layout: Path, pairs: list[tuple[str, str]],
                 options: list[str]) -> list[dict]:
    """Every channel of image equals range on its pair, key by key (exact)."""
    channels = _json_lines(["image", capture, "--layout", layout, "--json", "--per-channel",
                            *options])
    assert len(channels) == len(pairs)
    for (s, r), channel in zip(pairs, channels, strict=True):
        assert (channel["signal"], channel["reference"]) == (s, r)
        (ranged,) = _json_lines(["range", capture, "--signal", s, "--reference", r,
                                 "--json", *options])
        mine = {k: channel[k] for k in SHARED}
        theirs = {k: ranged[k] for k in SHARED}
        assert mine == theirs, (s, r)
    return channels


@pytest.fixture(scope="module")
def image_scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scene")
    _run(["simulate", "image", "-o", folder, "--channels", "12", "--sample-rate", "40GS/s",
          "--duration", "400ns", "--snr", "0dB"])
    layout = folder / "layout.csv"
    from randlidar_cli.io.layout import read_layout

    return folder / "image.bin", layout, read_layout(layout).pairs


def test_simulated_image_scene_agrees_with_range(image_scene):
    capture, layout, pairs = image_scene
    channels = assert_agree(capture, layout, pairs, ["--window", "100ns"])
    detected = [c["detected"] for c in channels]
    assert any(detected)       # a comparison of NaNs only would prove nothing
    assert any(c["precision_m"] for c in channels if c["detected"])


def test_options_reach_both_the_same_way(image_scene):
    """A tolerance below the spread (detection probability < 1), another threshold and a
    range gate: image honours them exactly as range does (image dropped --tolerance)."""
    capture, layout, pairs = image_scene
    channels = assert_agree(capture, layout, pairs,
                            ["--window", "50ns", "--tolerance", "0.05mm", "--threshold",
                             "2.5dB", "--max-distance", "2m"])
    probs = [c["detection_probability"] for c in channels if c["detected"]]
    assert probs and min(probs) < 1


def test_parallel_sample_agrees_with_range():
    """The issue's case: sample_data/parallel channel 1 (0.159931 m from range)."""
    sample = Path(__file__).resolve().parents[1] / "sample_data" / "parallel"
    pairs = [("S1", "R1"), ("S2", "R2")]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        channels = assert_agree(sample / "parallel.bin", _layout(Path(tmp), pairs), pairs,
                                ["--window", "200ns"])
    assert channels[0]["distance_m"] == pytest.approx(0.159931, abs=1e-6)


def test_real_capture_pairs_agree_with_range(tmp_path):
    """Pairs from the real DSO90404A record (3 channels of 131,072 samples at 2 MSa/s):
    S = a channel delayed by whole samples plus another real channel as noise, R = the
    channel; 16 windows of 4 ms."""
    path = REAL / "keysight-dso90404a" / "test.bin"
    if not path.exists():
        pytest.skip(f"{path} not here")
    cap = io.read(path)
    x = {w.label: np.asarray(w.samples, np.float64) for w in cap.waveforms}
    dt = cap.waveforms[0].dt
    records, pairs = [], []
    for k, (src, noise, delay, gain) in enumerate(
            (("Channel 2", "Channel 3", 7, 0.5), ("Channel 3", "Channel 1", 3, 1.0),
             ("Channel 2", "Channel 1", 40, 2.0)), 1):
        r, n = x[src], x[noise]
        s = np.concatenate([r[:delay], r[:-delay]]) + gain * (n - n.mean()) / n.std() * r.std()
        records += [Waveform(s.astype(np.float32), dt, label=f"S{k}"),
                    Waveform(r.astype(np.float32), dt, label=f"R{k}")]
        pairs.append((f"S{k}", f"R{k}"))
    built = tmp_path / "real_pairs.h5"
    io.write(records, built)
    channels = assert_agree(built, _layout(tmp_path, pairs), pairs,
                            ["--window", "4ms", "--tolerance", "0.5m"])
    # the third pair drowns in its noise (mean PSL ~2.9 dB): undetected by both alike
    assert [c["detected"] for c in channels] == [True, True, False]
    c = 299_792_458.0
    for channel, delay in zip(channels[:2], (7, 3), strict=True):
        assert channel["distance_m"] == pytest.approx(c * delay * dt / 2, rel=0.01)
        assert channel["precision_m"] > 0 and 0 < channel["detection_probability"] < 1
