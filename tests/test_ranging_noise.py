"""Ranging under noise against an independent chaotic-intensity model, with known answers.

The model is written here, not taken from our simulator: a complex Gaussian optical field
with a flat spectrum 15 GHz wide, its intensity ``|E|^2`` (a chaotic light's), through a
first-order 1.5 GHz detector, the echo delayed *exactly* by a phase ``exp(-2 pi i f tau)``
on the intensity's spectrum (a fractional number of samples at 128 GS/s).  Noise is white
at the sample rate (a fast scope's) or shaped by the detector, on the signal only or on
both traces, with the paper's SNR: noise std ``10**(-SNR/20)`` times the trace's.

Against it, the paper's plain estimator on the same 200 ns windows, written here too:
the lag of the maximal correlation in the gate (``numpy.fft`` per window), detected when
its PSL (peak over 3 std of the gate outside +-0.5 ns of it) exceeds 3 dB.
"""

import json

import numpy as np
import pytest

from randlidar_cli.analysis.ranging import range_pair

DT = 1 / 128e9
N = 25_600                      # 200 ns windows
LIGHT = 299_792_458.0
TRUTH = 0.30                    # m: 256.18 samples of round trip
TOLERANCE = 0.01                # m: a detection counts within 1 cm of the truth
GATE_M = 1.0                    # both methods search 0..1 m
EXCLUDE = 64                    # plain PSL: lags within 0.5 ns of the peak are not background


def chaotic_pair(windows, rng, optical_hz=15e9, detector_hz=1.5e9):
    """(signal, reference), unit variance: the echo is the reference delayed 2 D / c.

    The field is drawn at 32 GS/s (its intensity's spectrum, |f| <= 15 GHz, fits below
    16 GHz without aliasing), and the detected intensity is brought to 128 GS/s by
    zero-padding its spectrum: exact band-limited interpolation."""
    n, up = windows * N, 4
    m = n // up
    f = np.fft.fftfreq(m, DT * up)
    coeff = rng.standard_normal(m) + 1j * rng.standard_normal(m)
    intensity = np.abs(np.fft.ifft(np.where(np.abs(f) <= optical_hz / 2, coeff, 0))) ** 2
    spec = np.zeros(n // 2 + 1, complex)
    spec[:m // 2 + 1] = np.fft.rfft(intensity - intensity.mean())
    fr = np.fft.rfftfreq(n, DT)
    spec /= 1 + 1j * fr / detector_hz
    delay = 2 * TRUTH / LIGHT
    reference = np.fft.irfft(spec, n)
    signal = np.fft.irfft(spec * np.exp(-2j * np.pi * fr * delay), n)  # periodic: exact
    return signal / signal.std(), reference / reference.std()


def detector_noise(n, rng, detector_hz=1.5e9):
    fr = np.fft.rfftfreq(n, DT)
    x = np.fft.irfft(np.fft.rfft(rng.standard_normal(n)) / (1 + 1j * fr / detector_hz), n)
    return x / x.std()


def plain_argmax(s, r):
    """Per window: distance at the whole-sample argmax in the gate, and detected."""
    hi = int(2 * GATE_M / LIGHT / DT)
    sw, rw = s.reshape(-1, N), r.reshape(-1, N)
    sw = sw - sw.mean(axis=1, keepdims=True)
    rw = rw - rw.mean(axis=1, keepdims=True)
    size = 2 * N                                     # no wrap-around for lags 0..hi
    c = np.fft.irfft(np.fft.rfft(sw, size) * np.conj(np.fft.rfft(rw, size)), size)
    c = c[:, :hi + 1] / (N * sw.std(axis=1, keepdims=True) * rw.std(axis=1, keepdims=True))
    k = c.argmax(axis=1)
    lags = np.arange(hi + 1)
    psl = np.array([10 * np.log10(c[w, k[w]] / (3 * c[w, np.abs(lags - k[w]) > EXCLUDE].std()))
                    if c[w, k[w]] > 0 else -np.inf for w in range(len(k))])
    return LIGHT * k * DT / 2, psl > 3.0


def scores(distance, detected):
    """Detection probability, |mean - truth|, RMS error against the truth (detected)."""
    hits = detected & (np.abs(distance - TRUTH) <= TOLERANCE)
    d = distance[detected]
    if d.size == 0:
        return hits.mean(), np.nan, np.nan, 0
    return hits.mean(), abs(d.mean() - TRUTH), float(np.sqrt(np.mean((d - TRUTH) ** 2))), d.size


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(2026)
    s, r = chaotic_pair(100, rng)
    noise = {"white": (rng.standard_normal(s.size), rng.standard_normal(s.size)),
             "detector": (detector_noise(s.size, rng), detector_noise(s.size, rng))}
    return s, r, noise


CASES = ([("white", True, snr, 100) for snr in range(-10, 13, 2)]
         + [(kind, both, snr, 40) for kind, both in (("white", False), ("detector", False),
                                                   ("detector", True))
            for snr in (-10, -8, -4, 2, 12)])


@pytest.mark.parametrize(("kind", "both", "snr", "windows"), CASES)
def test_never_worse_than_the_plain_argmax(model, kind, both, snr, windows):
    s0, r0, noise = model
    n = windows * N
    scale = 10 ** (-snr / 20)
    s = s0[:n] + scale * noise[kind][0][:n]
    r = r0[:n] + (scale * noise[kind][1][:n] if both else 0.0)
    res = range_pair(s, r, DT, window_s=N * DT, min_distance_m=0.0, max_distance_m=GATE_M,
                     truth_m=TRUTH, tolerance_m=TOLERANCE)
    table = res.window_table
    ours = scores(table["distance_m"], table["detected"])
    plain = scores(*plain_argmax(s, r))
    assert res.windows == windows
    assert res.detection_probability == pytest.approx(ours[0])
    # detection: which windows cross 3 dB differs with the lobe definitions; 2 windows slack
    assert ours[0] >= plain[0] - 2 / windows, (ours, plain)
    if ours[3] >= 10 and plain[3] >= 10:
        # plain is whole-sample: at 256.18 samples its best is a 0.21 mm bias, no spread
        assert ours[1] <= plain[1] + 1e-4, (ours, plain)
        assert ours[2] <= plain[2] * 1.1 + 2e-5, (ours, plain)
    if snr >= -4 or kind == "white" or not both:
        # the paper's regime: the target found in every window, to a fraction of a mm
        assert ours[0] == 1.0 and ours[2] < 1.0e-3, ours


def test_the_issue_case_white_noise_at_0_db(tmp_path, run_cli):
    """The reported command: white scope noise at 0 dB on a 30 cm target, 100 windows."""
    out = run_cli("simulate", "single", "-o", tmp_path / "vw", "--distance", "30cm",
                  "--duration", "20us", "--noise-band", "white", "--snr", "0dB", "--seed", "3")
    assert out.exit_code == 0, out.output
    got = run_cli("range", tmp_path / "vw" / "single.bin", "--window", "200ns", "--json")
    assert got.exit_code == 0, got.output
    result = json.loads(got.stdout)
    assert result["distance_m"] == pytest.approx(0.300, abs=0.002)
    assert result["precision_m"] <= 1.5e-3
    assert result["detection_probability"] >= 0.95
    assert result["detected"] is True
    assert result["correlation_band_hz"] is not None     # the white floor was found


def correlation_fwhm(lowpass_hz=None, optical_hz=15e9, detector_hz=1.5e9):
    """FWHM (s) of the model's correlation peak, from its spectrum: the intensity of a
    flat-spectrum field has a triangular spectrum ``1 - |f| / B_opt``, times the detector's
    ``1 / (1 + (f / B)^2)`` and, pre-filtered, the filter's ``|H|^2`` on each trace."""
    step = 1e-13
    n = 2 ** 20
    f = np.fft.rfftfreq(n, step)
    power = np.clip(1 - f / optical_hz, 0, None) / (1 + (f / detector_hz) ** 2)
    if lowpass_hz is not None:
        power /= 1 + (f / lowpass_hz) ** 16          # |H|^2 of an order-8 Butterworth
    c = np.fft.irfft(power, n)
    half = c[0] / 2
    k = int(np.argmax(c[: n // 2] < half))
    return 2 * step * (k - 1 + (c[k - 1] - half) / (c[k - 1] - c[k]))


def test_fwhm_and_lowpass_prefilter_against_the_model_spectrum(model):
    s0, r0, noise = model
    n = 40 * N
    s, r = s0[:n] + noise["white"][0][:n], r0[:n] + noise["white"][1][:n]   # 0 dB, both
    kwargs = dict(window_s=N * DT, min_distance_m=0.0, max_distance_m=GATE_M, truth_m=TRUTH)
    auto = range_pair(s, r, DT, **kwargs)
    assert auto.correlation_band_hz is not None
    assert auto.fwhm_s == pytest.approx(correlation_fwhm(), rel=0.03)
    slow = range_pair(s, r, DT, lowpass_hz=2e9, **kwargs)
    expected = correlation_fwhm(2e9)
    assert expected > 1.1 * correlation_fwhm()                # the filter widens the peak
    assert slow.fwhm_s == pytest.approx(expected, rel=0.03)
    assert slow.distance_m == pytest.approx(TRUTH, abs=5e-4)  # zero phase: no lag moved
    assert slow.detection_probability == 1.0
    from randlidar_cli.errors import DataError

    with pytest.raises(DataError, match="lowpass"):
        range_pair(s, r, DT, lowpass_hz=70e9, **kwargs)


def test_one_window_alone_is_filtered_as_in_a_batch(model):
    """A window ranged alone (``--windows 1``, one segment, a short capture) has one
    correlation row: the band estimate must still find the white floor (it used to need
    many rows, and a single row went unfiltered: RMS error 1.8 mm instead of 0.4 mm at
    -10 dB on these windows)."""
    s0, r0, noise = model
    scale = 10 ** (10 / 20)                                     # -10 dB, both traces
    kwargs = dict(min_distance_m=0.0, max_distance_m=GATE_M)
    errors, bands = [], []
    for w in range(10):
        part = slice(w * N, (w + 1) * N)
        res = range_pair(s0[part] + scale * noise["white"][0][part],
                         r0[part] + scale * noise["white"][1][part], DT, **kwargs)
        bands.append(res.correlation_band_hz)
        errors.append(res.window_table["candidate_distance_m"][0] - TRUTH)
    assert all(b is not None and 2e9 < b < 32e9 for b in bands), bands
    n = 10 * N
    batch = range_pair(s0[:n] + scale * noise["white"][0][:n],
                       r0[:n] + scale * noise["white"][1][:n], DT, window_s=N * DT, **kwargs)
    rms_alone = float(np.sqrt(np.mean(np.square(errors))))
    rms_batch = float(np.sqrt(np.mean(np.square(batch.window_table["candidate_distance_m"]
                                                - TRUTH))))
    assert rms_alone < 1.5 * rms_batch + 5e-5, (rms_alone, rms_batch)


def test_no_filter_when_the_band_reaches_past_a_quarter_of_nyquist(model):
    """At 4 GS/s the model's (aliased) detector spectrum fills the whole Nyquist band and
    its upper quarter is signal, not a white floor: nothing may be filtered (a spurious
    0.83 GHz band used to widen the FWHM from 0.29 to 0.67 ns and cost 1.8 dB of PSL)."""
    s0, r0, _ = model
    step = 32                                               # 128 GS/s -> 4 GS/s
    n = 16 * N
    res = range_pair(s0[:n:step], r0[:n:step], DT * step, window_s=N * DT,
                     min_distance_m=0.0, max_distance_m=2.0, truth_m=TRUTH)
    assert res.correlation_band_hz is None
    assert res.fwhm_s < 2 * correlation_fwhm()              # 0.29 ns; analytic 0.20 ns
    assert res.distance_m == pytest.approx(TRUTH, abs=5e-4)
    assert res.detection_probability == 1.0
