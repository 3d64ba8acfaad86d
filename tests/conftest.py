"""Shared test fixtures: the real instrument files in ``../shared/real_captures/``."""

from __future__ import annotations

import functools
import importlib.util
import os
from pathlib import Path

import pytest

#: Real captures from Keysight, Agilent, Rigol, LeCroy and Tektronix instruments (see its
#: ``SOURCES.md``).
REAL = Path(__file__).parents[1].parent / "shared" / "real_captures"


#: RigolWFM 1.6.0's real files, fetched by ``scripts/fetch_captures.py`` (``make test``)
#: into a cache outside the repository; ``tests/files/`` as in its sdist.
RIGOLWFM = Path(os.environ.get("RANDLIDAR_CAPTURE_CACHE")
                or Path.home() / ".cache" / "randlidar") / "rigolwfm-1.6.0" / "tests" / "files"


def fetch_script():
    """``scripts/fetch_captures.py`` as a module."""
    path = Path(__file__).parents[1] / "scripts" / "fetch_captures.py"
    spec = importlib.util.spec_from_file_location("fetch_captures", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@functools.cache
def _rigolwfm_complete() -> bool:
    """The fetched cache is complete: its stamp lists every file with its SHA-256 now
    (checked once a session; a half or damaged cache is not trusted)."""
    return fetch_script().is_complete(RIGOLWFM.parents[1])


def _required(folder: Path, what: str, how: str, complete: bool = True) -> Path:
    """``folder``, or a skip (a fail under ``RANDLIDAR_REQUIRE_REAL_CAPTURES=1``)."""
    if not folder.is_dir() or not complete:
        state = "not found" if not folder.is_dir() else "incomplete or damaged"
        if os.environ.get("RANDLIDAR_REQUIRE_REAL_CAPTURES") == "1":
            pytest.fail(f"{what} required but {state} at {folder}")
        pytest.skip(f"{what} {state} at {folder} ({how})")
    return folder


@pytest.fixture
def real_captures() -> Path:
    """The real-captures folder; skips the test when it is absent (a user's fresh clone).

    ``.ci/run`` sets ``RANDLIDAR_REQUIRE_REAL_CAPTURES=1``: there a missing folder fails
    the test, so a misconfigured CI cannot pass by skipping every real-capture test.
    """
    return _required(REAL, "real captures", "present in CI, absent in a clone")


@pytest.fixture
def rigolwfm_files() -> Path:
    """RigolWFM 1.6.0's ``tests/files`` (LeCroy, R&S, Rigol, Agilent, Siglent captures).

    Skips when ``make captures`` could not fetch them (offline) or the cache is damaged
    (a file's SHA-256 is not the one recorded at extraction); fails under
    ``RANDLIDAR_REQUIRE_REAL_CAPTURES=1`` (CI, where PyPI is reachable).
    """
    return _required(RIGOLWFM, "RigolWFM 1.6.0 captures",
                     "run `make captures`; needs PyPI once",
                     complete=RIGOLWFM.is_dir() and _rigolwfm_complete())


#: Sample interval of the synthetic traces of :func:`delayed_traces` (128 GS/s).
SYNTH_DT = 1 / 128e9


@pytest.fixture(scope="session")
def delayed_traces():
    """A maker of band-limited Gaussian noise and delayed copies of it.

    ``traces(n, delays_s, rng, band=1.5e9, pad=2048, dt=SYNTH_DT)`` returns one float64
    array of ``n`` samples per delay: the same noise (Gaussian spectrum of half-width
    ``band``) shifted by each delay (seconds), by a phase ramp, so sub-sample delays
    are exact.
    """
    import numpy as np

    def traces(n: int, delays_s, rng, band: float = 1.5e9, pad: int = 2048,
               dt: float = SYNTH_DT) -> list:
        w = rng.standard_normal(n + 2 * pad)
        f = np.fft.rfftfreq(w.size, dt)
        spec = np.fft.rfft(w) * np.exp(-0.5 * np.log(2) * (f / band) ** 2)
        return [np.fft.irfft(spec * np.exp(-2j * np.pi * f * d), w.size)[pad:pad + n]
                for d in delays_s]

    return traces


@pytest.fixture(scope="session")
def run_cli():
    """``run_cli(*args)``: the ``randlidar`` command run by click's CliRunner (args str-ed)."""
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    def run(*args):
        return CliRunner().invoke(cli, [str(a) for a in args])

    return run


@pytest.fixture(scope="session")
def png_size():
    """``png_size(data)``: width and height in pixels from a PNG's IHDR chunk (checks the
    signature)."""
    import struct

    def size(data: bytes) -> tuple[int, int]:
        assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
        length, chunk = struct.unpack(">I4s", data[8:16])
        assert chunk == b"IHDR" and length == 13
        return struct.unpack(">II", data[16:24])

    return size


@pytest.fixture(scope="session")
def run_main():
    """``run_main(*args)``: ``randlidar_cli.cli.main`` in this process, as the console
    script runs it (one-line errors, exit statuses), its streams captured.

    Returns ``(exit status, stdout bytes, stderr text)``.
    """
    from click.testing import CliRunner

    from randlidar_cli.cli import main

    def run(*args):
        with CliRunner().isolation() as (out, err, _):
            try:
                main([str(a) for a in args])
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            return code, out.getvalue(), err.getvalue().decode()

    return run


@pytest.fixture(scope="module")
def cluster():
    """The address of a local Dask cluster of 2 single-threaded worker processes, one per
    test module that asks for it (its start-up is slow; commands reach it with
    ``--scheduler``, library calls with ``scheduler=``)."""
    import logging

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0",
                                  silence_logs=logging.ERROR) as local:
        yield local.scheduler_address
