"""Cross-correlation primitives: convention, lag sign, batches, sub-sample peak, FWHM."""

import numpy as np
import pytest
import scipy.signal

from randlidar_cli.analysis import correlation as C
from randlidar_cli.errors import DataError


def band_limited_pair(n, dt, band_hz, delay_s, rng, pad=512, shape="gauss"):
    """(signal, reference): band-limited noise and the same noise delayed by ``delay_s``.

    The delay is applied in the frequency domain (exact for any fraction of a sample).
    ``shape="gauss"``: Gaussian spectrum, power -3 dB at ``band_hz``; ``"brick"``: cut.
    """
    w = rng.standard_normal(n + 2 * pad)
    f = np.fft.rfftfreq(w.size, dt)
    spec = np.fft.rfft(w)
    if shape == "gauss":
        spec *= np.exp(-0.5 * np.log(2) * (f / band_hz) ** 2)
    else:
        spec[f > band_hz] = 0
    ref = np.fft.irfft(spec, w.size)[pad:pad + n]
    sig = np.fft.irfft(spec * np.exp(-2j * np.pi * f * delay_s), w.size)[pad:pad + n]
    return sig, ref


def direct(s, r, lags):
    """The definition, summed by hand: c[k] = sum_t s[t+k] r[t] / min(N)."""
    s, r = C.normalise(s), C.normalise(r)
    out = []
    for k in lags:
        total = sum(s[t + k] * r[t] for t in range(len(r)) if 0 <= t + k < len(s))
        out.append(total / min(len(s), len(r)))
    return np.array(out)


def test_normalise_mean_variance_copy_and_integers():
    x = np.array([30000, 30001, 29999, 30002], dtype=np.int16)  # sums overflow int16
    y = C.normalise(x)
    assert y.dtype == np.float64
    assert abs(y.mean()) < 1e-12 and abs(y.std() - 1) < 1e-12
    f = np.arange(5, dtype=np.float32)
    C.normalise(f)
    assert f[1] == 1.0  # input untouched
    rows = C.normalise(np.array([[1.0, 2, 3], [5, 5, 6]]))
    np.testing.assert_allclose(rows.std(axis=1), 1)


@pytest.mark.parametrize("bad", [np.full(10, 0.3), np.zeros(4, np.int8), np.array([])])
def test_normalise_refuses_constant_or_empty(bad):
    with pytest.raises(DataError, match="no variance|no samples"):
        C.normalise(bad, "signal")


def test_identical_traces_give_one_at_zero_lag():
    x = np.random.default_rng(0).standard_normal(1000)
    lags, c = C.xcorr(x, 3 * x + 7, 1e-9)
    assert c[lags == 0][0] == pytest.approx(1.0, abs=1e-12)
    assert c.max() == c[lags == 0][0]


@pytest.mark.parametrize("delay", [5, -9])
def test_positive_lag_means_signal_after_reference(delay):
    rng = np.random.default_rng(1)
    r = rng.standard_normal(700)
    s = np.roll(r, delay)  # s[t] = r[t - delay]: arrives `delay` samples later
    lags, c = C.xcorr(s, r, 2e-10)
    assert lags[np.argmax(c)] == pytest.approx(delay * 2e-10)


@pytest.mark.parametrize("ns, nr, gate", [(97, 97, None), (120, 80, None), (80, 120, None),
                                          (101, 101, (-7e-9, 12e-9)), (64, 64, 5e-9)])
def test_xcorr_matches_definition(ns, nr, gate):
    rng = np.random.default_rng(ns + nr)
    s, r = rng.standard_normal(ns), rng.standard_normal(nr)
    lags, c = C.xcorr(s, r, 1e-9, gate)
    k = np.rint(lags / 1e-9).astype(int)
    np.testing.assert_allclose(c, direct(s, r, k), atol=1e-12)
    if gate is None:  # and scipy's full correlation, same convention
        ref = scipy.signal.correlate(C.normalise(s), C.normalise(r)) / min(ns, nr)
        np.testing.assert_array_equal(k, scipy.signal.correlation_lags(ns, nr))
        np.testing.assert_allclose(c, ref, atol=1e-12)


def test_batches_equal_single_correlations():
    rng = np.random.default_rng(2)
    sig, ref = rng.standard_normal((3, 600)), rng.standard_normal((4, 600))
    for gate in [(-20e-9, 35e-9), 3e-9, None]:
        lags, batch = C.xcorr_batch(sig, ref, 1e-9, gate)
        cmax, lag_max = C.xcorr_max(sig, ref, 1e-9, gate, dtype=np.float64, chunk=2)
        for i in range(3):
            for j in range(4):
                one_lags, one = C.xcorr(sig[i], ref[j], 1e-9, gate)
                np.testing.assert_allclose(lags, one_lags)
                np.testing.assert_allclose(batch[i, j], one, atol=1e-12)
                assert cmax[i, j] == pytest.approx(one.max(), abs=1e-12)
                assert lag_max[i, j] == one_lags[np.argmax(one)]
        pair_lags, pairs = C.xcorr_pairs(sig, ref[:3], 1e-9, gate, dtype=np.float64)
        for i in range(3):
            np.testing.assert_allclose(pairs[i], batch[i, i], atol=1e-12)


def test_gate_excluding_every_lag():
    x = np.random.default_rng(3).standard_normal(100)
    with pytest.raises(DataError, match="excludes every lag"):
        C.xcorr(x, x, 1e-9, (200e-9, 300e-9))


def test_parabolic_is_biased_gaussian_and_fft_are_not():
    """Band-limited (1.5 GHz) peaks sampled at 10 GS/s: ~3 samples FWHM."""
    rng = np.random.default_rng(4)
    dt = 1e-10
    errors = {"gaussian": [], "parabolic": [], "fft": []}
    for frac in np.linspace(0.05, 0.95, 10):
        s, r = band_limited_pair(8192, dt, 1.5e9, (7 + frac) * dt, rng)
        lags, c = C.xcorr(s, r, dt, (-40 * dt, 40 * dt))
        i = int(np.argmax(c))
        for method, errs in errors.items():
            errs.append(lags[i] / dt + C.peak_offset(c, i, method) - (7 + frac))
    worst = {m: np.abs(e).max() for m, e in errors.items()}
    assert worst["parabolic"] > 0.02          # several hundredths of a sample
    assert worst["gaussian"] < 0.005 and worst["fft"] < 0.005
    assert worst["parabolic"] > 5 * worst["gaussian"]


def test_fwhm_of_a_gaussian_and_lobe_of_a_sinc():
    x = np.arange(-200, 201)
    sigma = 7.3
    g = np.exp(-0.5 * (x / sigma) ** 2)
    assert C.fwhm(g, 200, 2e-12) == pytest.approx(2 * np.sqrt(2 * np.log(2)) * sigma * 2e-12,
                                                  rel=2e-3)
    sinc = np.sinc((x - 0.3) / 10.0)  # zeros at x = 0.3 +- 10
    lo, hi = C.central_lobe(sinc, 200)
    assert (lo, hi) == (190, 212)     # c[190] and c[211]: first samples past the zeros
    assert np.isnan(C.fwhm(np.ones(9), 4, 1.0))


@pytest.mark.parametrize("block", [None, 0, 64, 150])
@pytest.mark.parametrize("gate", [None, (0.0, 40e-9), (-30e-9, -5e-9), (-9e-9, 25e-9)])
def test_float32_pairs_match_scipy_per_row(gate, block):
    """Batched float32 windows (one long FFT, or overlap-save blocks; rows in chunks of
    2) against ``scipy.signal.correlate`` row by row (float64)."""
    rng = np.random.default_rng(9)
    sig = rng.standard_normal((5, 300)).astype(np.float32) * 40 + 1000  # DC offset
    ref = rng.standard_normal((5, 300)).astype(np.float32)
    sig[:, 20:] += 30 * ref[:, :-20]
    lags, c = C.xcorr_pairs(sig, ref, 1e-9, gate, chunk=2, block=block)
    assert c.dtype == np.float32 and c.shape == (5, lags.size)
    k = np.rint(lags / 1e-9).astype(int)
    for i in range(5):
        full = scipy.signal.correlate(C.normalise(sig[i]), C.normalise(ref[i])) / 300
        np.testing.assert_allclose(c[i], full[k + 299], atol=2e-6)
    same = C.xcorr_pairs(ref, ref, 1e-9, gate, block=block)[1]
    if gate is None or gate[0] <= 0 <= gate[1]:
        np.testing.assert_allclose(same[:, k == 0], 1.0, atol=1e-6)


def test_pairs_refuse_constant_rows_and_mismatched_shapes():
    rows = np.random.default_rng(10).standard_normal((3, 50))
    bad = rows.copy()
    bad[1] = 2.5
    for block in (0, 16):
        with pytest.raises(DataError, match=r"reference \(row 1\) has no variance"):
            C.xcorr_pairs(rows, bad, 1e-9, 5e-9, block=block, chunk=1)
    with pytest.raises(DataError, match="differ"):
        C.xcorr_pairs(rows, rows[:2], 1e-9)


def test_block_choice_narrow_gates_only():
    from randlidar_cli.analysis._fftpairs import choose_block

    assert choose_block(25_600, 0, 853) > 0            # 0-1 m at 128 GS/s: blocks
    assert choose_block(25_600, -25_599, 25_599) == 0  # every lag: one long FFT
    assert choose_block(100, -99, 99) == 0


@pytest.mark.parametrize("n, lo, hi", [(300, -160, 160), (300, -200, 40), (300, 5, 190),
                                       (300, -190, -3), (25_600, -64, 12_864)])
def test_short_circle_wraparound_is_corrected(n, lo, hi):
    """The long FFT runs on a circle shorter than ``n + max(|lo|, hi)`` (38,400 points
    instead of 38,880 for the default gate of a 25,600-sample window): the lags it wraps
    are corrected, so every lag equals ``scipy.signal.correlate`` (float64) as before."""
    from randlidar_cli.analysis import fft
    from randlidar_cli.analysis._fftpairs import circle_length, correlate_rows

    length = circle_length(n, lo, hi)
    assert length < fft.next_fast_len(n + max(-lo, hi, 0))      # the wrap is exercised
    rng = np.random.default_rng(n + hi)
    sig = rng.standard_normal((3, n)).astype(np.float32) * 3 + 7
    ref = rng.standard_normal((3, n)).astype(np.float32)
    sig[:, 20:] += ref[:, :-20]
    c = correlate_rows(sig, ref, lo, hi, np.float32, 1, chunk=2, block=0)
    for i in range(3):
        full = scipy.signal.correlate(C.normalise(sig[i]), C.normalise(ref[i])) / n
        np.testing.assert_allclose(c[i], full[np.arange(lo, hi + 1) + n - 1], atol=2e-7)


@pytest.mark.parametrize("value", [0.1, 1 / 3, 1234.567, -0.0071, 0.0])
@pytest.mark.parametrize("n", [50, 25_600, 256_000])
def test_constant_float32_rows_are_refused_whatever_their_rounding(value, n):
    """A constant float32 row whose value float32 sums cannot add exactly (0.1 V) keeps
    a residue of its mean after removal, up to 1e-4 of the mean; it is still a trace
    with no variance, refused by the long FFT, the overlap-save blocks and range_pair."""
    from randlidar_cli.analysis.ranging import range_pair

    rng = np.random.default_rng(n)
    rows = rng.standard_normal((3, n)).astype(np.float32)
    rows[1] = value
    for block in (0, 16):
        with pytest.raises(DataError, match=r"signal \(row 1\) has no variance"):
            C.xcorr_pairs(rows, rows[::-1].copy(), 1e-9, 5e-9, block=block)
    if n >= 25_600:
        with pytest.raises(DataError, match=r"signal( \(row 0\))? has no variance"):
            range_pair(rows[1], rows[0], 1 / 128e9, window_s=n / 128e9)


def test_nearly_constant_rows_with_variance_are_kept():
    """A 1 V offset carrying 1 uV of noise (std 1e-6 of the mean) has variance: kept,
    and its std is the samples' own (float64 reference)."""
    from randlidar_cli.analysis._fftpairs import centre_into

    rng = np.random.default_rng(3)
    x = (1.0 + 1e-6 * rng.standard_normal((2, 25_600))).astype(np.float32)
    std = centre_into(x, np.empty_like(x), "signal")
    np.testing.assert_allclose(std[:, 0], x.astype(np.float64).std(axis=1), rtol=1e-3)


@pytest.mark.parametrize("n, rtol", [(25_600, 2e-6), (65_536, 5e-6), (256_000, 2e-7)])
def test_centred_row_std_precision(n, rtol):
    """centre_into's float32 sums against float64: SIMD sums up to 65,536 samples a
    row, pairwise sums beyond (whose rounding does not grow with the row)."""
    from randlidar_cli.analysis._fftpairs import centre_into

    rng = np.random.default_rng(n)
    x = (0.05 + 0.01 * rng.standard_normal((4, n))).astype(np.float32)
    out = np.empty_like(x)
    std = centre_into(x, out, "signal")
    exact = x.astype(np.float64)
    np.testing.assert_allclose(std[:, 0], exact.std(axis=1), rtol=rtol)
    # the means' rounding: a DC residue of at most 1e-5 of the std (0.01)
    np.testing.assert_allclose(out, exact - exact.mean(axis=1, keepdims=True), atol=1e-7)
