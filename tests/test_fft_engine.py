"""The FFT engine (randlidar_cli.analysis.fft) against scipy.fft and numpy.fft.

The engine loads SciPy's compiled pocketfft on its own (no ``scipy.fft`` import at
start-up); its transforms must be those of ``scipy.fft`` bit for bit, and NumPy's to
rounding, for every dtype, length and axis the analyses use.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.fft

from randlidar_cli.analysis import fft


def test_the_direct_engine_loads_here():
    # on the supported SciPy the fast path is taken (else every start-up pays 0.4 s)
    assert fft.ENGINE == "pocketfft"


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int16, np.float16])
@pytest.mark.parametrize("n", [None, 999, 1000, 1536])
def test_rfft_and_irfft_equal_scipy_fft_bit_for_bit(dtype, n):
    rng = np.random.default_rng(3)
    x = (rng.standard_normal((3, 1000)) * 100).astype(dtype)
    ours, theirs = fft.rfft(x, n, axis=-1), scipy.fft.rfft(x, n, axis=-1)
    assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs)
    length = n or 1000
    back, back_scipy = fft.irfft(ours, length), scipy.fft.irfft(theirs, length)
    assert back.dtype == back_scipy.dtype and np.array_equal(back, back_scipy)
    # and a transform our code did not make: NumPy's (its own pocketfft build)
    reference = np.fft.rfft(np.asarray(x, np.float64), n, axis=-1)
    scale = np.abs(reference).max()
    tol = 1e-5 if ours.dtype == np.complex64 else 1e-12
    assert np.abs(ours - reference).max() <= tol * scale


def test_other_axes_strided_input_and_threads():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((64, 5, 7)).astype(np.float32)
    view = x[::2, :, 3]                                  # not contiguous
    for axis in (0, 1, -2):
        got = fft.rfft(x, axis=axis, workers=2)
        assert np.array_equal(got, scipy.fft.rfft(x, axis=axis, workers=2))
    assert np.array_equal(fft.rfft(view, axis=0), scipy.fft.rfft(view, axis=0))
    spec = fft.rfft(x, axis=0)
    assert np.array_equal(fft.irfft(spec, 64, axis=0, workers=-1),
                          scipy.fft.irfft(spec, 64, axis=0, workers=-1))


def test_next_fast_len_is_scipys():
    for target in (1, 7, 97, 1000, 12_929, 38_401, 51_199, 262_145):
        assert fft.next_fast_len(target) == scipy.fft.next_fast_len(target, real=True)
        assert fft.next_fast_len(target, False) == scipy.fft.next_fast_len(target)


def test_refusals_are_scipys():
    with pytest.raises(ValueError):
        fft.rfft(np.ones(4), 0)
    with pytest.raises(TypeError):
        fft.rfft(np.ones(4, complex))
    with pytest.raises(ValueError):
        fft.next_fast_len(0)


def test_the_image_path_imports_no_scipy():
    # what the engine is for: `image` and `range` start without scipy.fft's 0.4 s
    code = ("import sys, randlidar_cli.analysis.image, randlidar_cli.api.ranging; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_without_the_direct_engine_scipy_fft_does_the_same():
    # where SciPy's files are not where the loader looks, the engine is scipy.fft itself
    code = (
        "import importlib.util as u\n"
        "find = u.find_spec\n"
        "u.find_spec = lambda name, *a: None if name == 'scipy' else find(name, *a)\n"
        "from randlidar_cli.analysis import fft\n"
        "u.find_spec = find\n"
        "import numpy as np, scipy.fft\n"
        "x = np.random.default_rng(1).standard_normal((3, 1000)).astype(np.float32)\n"
        "assert fft.ENGINE == 'scipy.fft', fft.ENGINE\n"
        "assert np.array_equal(fft.rfft(x, 1200), scipy.fft.rfft(x, 1200))\n"
        "assert np.array_equal(fft.irfft(fft.rfft(x), 1000), scipy.fft.irfft("
        "scipy.fft.rfft(x), 1000))\n"
        "assert fft.next_fast_len(38401) == scipy.fft.next_fast_len(38401, real=True)\n"
        "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
