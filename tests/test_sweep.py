"""SNR sweep: noise added to a clean pair, and SNRs from truth.json / a noise capture."""

import json

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.analysis import sweep as S
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9
WINDOW = 25_600
LIGHT = 299_792_458.0


def test_added_noise_has_the_asked_snr(delayed_traces):
    rng = np.random.default_rng(0)
    (x,) = delayed_traces(8 * WINDOW, [0], rng)
    for shape in ("shaped", "white"):
        noisy = S.add_noise(x, 4.0, rng, shape)
        noise = noisy - (x - x.mean()) / x.std()
        assert 10 * np.log10(1 / noise.var()) == pytest.approx(4.0, abs=0.1)
    assert S.measured_snr_db(x + 0.5 * x.std() * rng.standard_normal(x.size),
                             0.5 * x.std() * rng.standard_normal(x.size)) == pytest.approx(
                                 10 * np.log10(4), abs=0.1)


def test_sweep_falls_at_low_snr_as_in_fig5(tmp_path, delayed_traces, run_cli):
    rng = np.random.default_rng(1)
    r, s = delayed_traces(20 * WINDOW, [0, 2 * 0.30 / LIGHT], rng)
    path = tmp_path / "clean.h5"
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(s.astype(np.float32), DT, label="S1")], path)
    out = run_cli("sweep", path, "--snr-db", "-16,4,10", "--windows", "20", "--truth", "30cm",
              "--min-distance", "0", "--max-distance", "1m", "--json", "-o", tmp_path / "o.h5")
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    assert set(got) == {"snr_db", "precision_m", "psl_db", "detection_probability"}
    assert got["snr_db"] == [-16, 4, 10]
    low, mid, high = got["detection_probability"]
    assert mid >= 0.95 and high >= 0.95 and low < 0.5
    assert got["precision_m"][1] < 3e-3 and got["precision_m"][2] < got["precision_m"][1]
    assert got["psl_db"][0] < got["psl_db"][1] < got["psl_db"][2]
    assert (tmp_path / "o.h5").exists()


def test_snr_from_truth_json(tmp_path, delayed_traces, run_cli):
    rng = np.random.default_rng(2)
    r, s = delayed_traces(4 * WINDOW, [0, 2 * 0.2 / LIGHT], rng)
    captures = []
    for snr in (0.0, 8.0):
        name = f"c{snr:g}.h5"
        noisy = S.add_noise(s, snr, rng)
        io.write([Waveform(r.astype(np.float32), DT, label="R1"),
                  Waveform(noisy.astype(np.float32), DT, label="S1")], tmp_path / name)
        captures.append({"file": name, "traces": [{"label": "S1", "snr_db": snr,
                                                   "distance_m": 0.2}]})
    (tmp_path / "truth.json").write_text(json.dumps({"captures": captures}))
    out = run_cli("sweep", tmp_path / "c*.h5", "--windows", "4", "--json", "--max-distance", "1m")
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    assert got["snr_db"] == [0.0, 8.0] and got["detection_probability"] == [1.0, 1.0]
    bad = run_cli("sweep", tmp_path / "c0.h5", "--snr-db", "1:0:1")
    assert bad.exit_code == 1 and "start:stop:step" in str(bad.exception)
