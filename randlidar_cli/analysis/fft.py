"""The real FFTs of every analysis: SciPy's pocketfft, without ``scipy.fft``'s start-up.

``import scipy.fft`` takes 0.4 s on the 2-core machines (SciPy's array-API layer imports
``numpy.testing``, ``numpy.f2py`` and ``scipy.special`` first): a fifth of the 2 s that a
live depth image may take, process start included.  The transforms themselves are
SciPy's compiled pocketfft (``scipy.fft._pocketfft.pypocketfft``), which batches rows in
SIMD lanes (four times NumPy's ``numpy.fft.rfft`` on 8 rows of float32).  This module
loads that extension from SciPy's installed files as it is, with no other SciPy module,
and checks it on a small transform against NumPy's; if anything differs (another SciPy
layout, another signature), it falls back to ``scipy.fft`` itself.  Either way the
numbers are pocketfft's, bit for bit those of ``scipy.fft.rfft``/``irfft``.

Functions take the arguments of their ``scipy.fft`` namesakes that the analyses use
(``n``, ``axis``, ``workers``), with the default ("backward") normalisation; float32
stays float32 (complex64 spectra), other input is computed in float64.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np

rfftfreq = np.fft.rfftfreq

_NORM_BACKWARD_FORWARD = 0       # pocketfft's inorm: no scaling on the forward transform
_NORM_BACKWARD_INVERSE = 2       # 1/n on the inverse


def _load_pocketfft() -> ModuleType | None:
    """SciPy's ``pypocketfft`` extension, loaded on its own; None where it cannot be."""
    try:
        spec = importlib.util.find_spec("scipy")
        if spec is None or not spec.submodule_search_locations:
            return None
        folder = Path(next(iter(spec.submodule_search_locations))) / "fft" / "_pocketfft"
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = folder / f"pypocketfft{suffix}"
            if path.is_file():
                break
        else:
            return None
        found = importlib.util.spec_from_file_location(
            "pypocketfft", path, loader=importlib.machinery.ExtensionFileLoader(
                "pypocketfft", str(path)))
        if found is None or found.loader is None:
            return None
        module = importlib.util.module_from_spec(found)
        found.loader.exec_module(module)
        # the signatures SciPy's own wrappers call, checked on a transform NumPy knows
        x = np.arange(12.0) ** 2
        spec_x = module.r2c(x, (0,), True, _NORM_BACKWARD_FORWARD, None, 1)
        back = module.c2r(spec_x, (0,), 12, False, _NORM_BACKWARD_INVERSE, None, 1)
        if not (np.allclose(spec_x, np.fft.rfft(x)) and np.allclose(back, x)
                and module.good_size(7, True) == 8 and module.good_size(7, False) == 7):
            return None
        return module
    except Exception:  # noqa: BLE001 - any surprise: scipy.fft's own path
        return None


_POCKETFFT = _load_pocketfft()
#: Which engine runs: ``"pocketfft"`` (loaded directly) or ``"scipy.fft"``.
ENGINE = "pocketfft" if _POCKETFFT is not None else "scipy.fft"


def _threads(workers: int) -> int:
    """``workers`` as ``scipy.fft`` reads it (negative: counted back from the cores)."""
    if workers < 0:
        import os

        workers += 1 + (os.cpu_count() or 1)
    if workers < 1:
        raise ValueError("workers must not be zero")
    return int(workers)


def _real(x) -> np.ndarray:
    x = np.asarray(x)
    if x.dtype not in (np.float32, np.float64):
        if np.iscomplexobj(x):
            raise TypeError("x must be a real sequence")
        x = x.astype(np.float32 if x.dtype == np.float16 else np.float64)
    return x


def _fit(x: np.ndarray, n: int, axis: int) -> np.ndarray:
    """``x`` cut or zero-padded to ``n`` along ``axis`` (as ``scipy.fft`` does)."""
    size = x.shape[axis]
    if size == n:
        return x
    if n < 1:
        raise ValueError(f"invalid number of data points ({n}) specified")
    if size > n:
        index = [slice(None)] * x.ndim
        index[axis] = slice(0, n)
        return x[tuple(index)]
    shape = list(x.shape)
    shape[axis] = n
    out = np.zeros(shape, x.dtype)
    index = [slice(None)] * x.ndim
    index[axis] = slice(0, size)
    out[tuple(index)] = x
    return out


def rfft(x, n: int | None = None, axis: int = -1, workers: int = 1) -> np.ndarray:
    """Spectrum of real rows, as ``scipy.fft.rfft(x, n, axis, workers=workers)``."""
    if _POCKETFFT is None:
        import scipy.fft

        return scipy.fft.rfft(x, n, axis=axis, workers=workers)
    x = _real(x)
    axis = axis % x.ndim
    if n is not None:
        x = _fit(x, n, axis)
    elif x.shape[axis] < 1:
        raise ValueError(f"invalid number of data points ({x.shape[axis]}) specified")
    return _POCKETFFT.r2c(x, (axis,), True, _NORM_BACKWARD_FORWARD, None,
                          _threads(workers))


def irfft(x, n: int | None = None, axis: int = -1, workers: int = 1) -> np.ndarray:
    """Real rows of a spectrum, as ``scipy.fft.irfft(x, n, axis, workers=workers)``."""
    if _POCKETFFT is None:
        import scipy.fft

        return scipy.fft.irfft(x, n, axis=axis, workers=workers)
    x = np.asarray(x)
    if x.dtype not in (np.complex64, np.complex128):
        x = x.astype(np.complex64 if x.dtype in (np.float32, np.complex64)
                     else np.complex128)
    axis = axis % x.ndim
    if n is None:
        n = (x.shape[axis] - 1) * 2
        if n < 1:
            raise ValueError(f"invalid number of data points ({n}) specified")
    else:
        x = _fit(x, n // 2 + 1, axis)
    return _POCKETFFT.c2r(x, (axis,), n, False, _NORM_BACKWARD_INVERSE, None,
                          _threads(workers))


def next_fast_len(target: int, real: bool = True) -> int:
    """The smallest length >= ``target`` that pocketfft transforms fast
    (``scipy.fft.next_fast_len``)."""
    if _POCKETFFT is None:
        import scipy.fft

        return scipy.fft.next_fast_len(target, real=real)
    if target < 1:
        raise ValueError("target must be a positive integer")
    return int(_POCKETFFT.good_size(int(target), bool(real)))
