import numpy as np
import pytest

from randlidar_cli.waveform import Capture, Waveform, normalise_label


def test_derived_quantities_are_computed():
    w = Waveform(np.zeros(1000, np.float32), dt=1 / 128e9, t0=-5e-9)
    assert w.sample_rate == pytest.approx(128e9)
    assert w.duration == pytest.approx(1000 / 128e9)
    assert w.time[0] == -5e-9 and w.time[-1] == pytest.approx(-5e-9 + 999 / 128e9)
    assert w.points == 1000 and w.segments == 1 and not w.is_segmented


def test_int16_codes_are_scaled_to_float32_without_wrapping():
    raw = np.array([32767, -32768, 0], np.int16)
    w = Waveform(raw, dt=1e-9, y_increment=1e-3, y_origin=0.5)
    v = w.samples
    assert v.dtype == np.float32
    np.testing.assert_allclose(v, [32.767 + 0.5, -32.768 + 0.5, 0.5], rtol=1e-6)
    # sums of int16 codes would wrap; the float32 samples do not
    assert float(w.samples.sum()) == pytest.approx(1.5 - 0.001, rel=1e-5)


def test_float32_samples_are_not_copied():
    raw = np.arange(10, dtype=np.float32)
    w = Waveform(raw, dt=1e-9)
    assert w.samples is raw
    np.testing.assert_array_equal(w.block(2, 5), [2, 3, 4])


def test_segmented_block_and_blocks():
    raw = np.arange(12, dtype=np.float32).reshape(3, 4)
    w = Waveform(raw, dt=1e-9)
    assert w.segments == 3 and w.points == 4
    np.testing.assert_array_equal(w.block(1, 3, segment=2), [9, 10])
    with pytest.raises(ValueError):
        w.block(0, 1)
    blocks = list(Waveform(np.arange(10, dtype=np.float32), dt=1).iter_blocks(4))
    assert [len(b) for b in blocks] == [4, 4, 2]


def test_nonfinite_position_is_reported():
    raw = np.zeros((2, 5), np.float32)
    raw[1, 3] = np.nan
    assert Waveform(raw, dt=1).nonfinite() == (1, 3)
    assert Waveform(np.zeros(5, np.float32), dt=1).nonfinite() is None


@pytest.mark.parametrize("dt", [0.0, -1e-9, float("nan"), float("inf")])
def test_bad_dt_is_refused(dt):
    with pytest.raises(ValueError):
        Waveform(np.zeros(3, np.float32), dt=dt)


def test_capture_label_lookup():
    ws = tuple(Waveform(np.zeros(3, np.float32), dt=1, label=label)
               for label in ("CH1", "Channel 2", "EXT"))
    cap = Capture(path=__import__("pathlib").Path("x.bin"), format="keysight-bin", waveforms=ws)
    assert cap.get("Channel 1").label == "CH1"
    assert cap.get("2").label == "Channel 2"
    assert cap["EXT"].label == "EXT"
    with pytest.raises(KeyError, match="x.bin: no waveform labelled 'Channel 9'"):
        cap.get("Channel 9")
    assert normalise_label("chan3") == "channel 3"
