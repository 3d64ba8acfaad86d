"""Fetch the real oscilloscope files that RigolWFM 1.6.0 publishes, into a cache outside
the repository (``make test`` runs this before pytest).

The files are the test fixtures of RigolWFM (Scott Prahl, BSD-3-Clause), shipped in its
PyPI source distribution: LeCroy ``.trc`` (``LECROY_1_0`` and ``LECROY_2_3``), Rohde &
Schwarz RTP ``.bin``/``.Wfm.bin`` exports with the scope's own CSV, Rigol MSO5000/DHO and
Agilent MSO-X ``.bin`` files, and Siglent ``.bin`` files (a format we do not read).  The
sdist is fetched with ``pip download`` (so pip's index configuration applies), checked
against the SHA-256 pinned here, and only the files listed below are extracted, to
``${RANDLIDAR_CAPTURE_CACHE:-~/.cache/randlidar}/rigolwfm-1.6.0/`` keeping their paths in
the sdist (``tests/files/...``) and its ``LICENSE.txt``.  Nothing is written into the
repository.

Idempotent: a complete cache is detected by a stamp and left alone (no network).  Beside
the stamp, ``.sha256`` lists the SHA-256 of every extracted file (taken from the verified
sdist), and a cache is complete only when every file still has it: a file damaged or cut
short in the cache is fetched again, never trusted (the tests' ``rigolwfm_files`` fixture
makes the same check).  The files are extracted into a staging folder renamed into place,
so an interrupted run leaves no half cache under the target's name; concurrent runs take
turns on a lock file beside the cache (``rigolwfm-1.6.0.lock``).  Never fails the build:
offline, or on a checksum mismatch, it prints one line and exits 0; the tests that need
the files then skip (or fail under ``RANDLIDAR_REQUIRE_REAL_CAPTURES=1``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: runs are not serialised
    fcntl = None

PACKAGE, VERSION = "RigolWFM", "1.6.0"
SDIST = f"rigolwfm-{VERSION}.tar.gz"
#: SHA-256 of the sdist on PyPI (checked on 2026-12-16 against a fresh ``pip download``).
SDIST_SHA256 = "d01a5ef31e8093892c69972449c2ab1357808f4c03096dcc6cf5bb83d5532c87"
ROOT = f"rigolwfm-{VERSION}"
#: The members extracted (paths inside the sdist, below ``ROOT``).
MEMBERS = (
    "LICENSE.txt",
    *(f"tests/files/trc/{n}" for n in (
        "lecroy_1.trc", "lecroy_2.trc", "lecroy_3.trc", "lecroy_4.trc",
        "trace1.000", "trace2.000", "trace3.000", "trace4.000")),
    *(f"tests/files/rs/rs_rtp_{n}{ext}" for n in ("01", "02", "03", "04", "05")
      for ext in (".bin", ".Wfm.bin")),
    *(f"tests/files/rs/rs_rtp_{n}.Wfm.csv" for n in ("01", "02", "04", "05")),
    "tests/files/rs/rs_rtp_history_01.bin",
    *(f"tests/files/bin/{n}.bin" for n in (
        "MSO5000-A", "MSO5000-B", "MSO5074-B", "DHO824-ch1", "DHO824-ch1234", "DHO1074",
        "agilent_msox4154a_01", "SDS814X-3v0-probe10x", "SDS814X-3v0-probe1x",
        "SDS814X-4v5-dc", "SDS814X-amps-300ma", "SDS814X-math-c1", "SDS814X-math-f1",
        "SDS814X-zoom-z1")),
    "tests/files/wfm/DS1052E.csv",  # a converter's CSV of the real DS1052E.wfm (not shipped)
)
STAMP = ".complete"
#: ``SHA-256  member`` lines of the extracted files (beside the stamp, which keeps the
#: sdist's SHA-256 alone, as older copies of this script expect).
HASHES = ".sha256"


def cache_dir() -> Path:
    """``${RANDLIDAR_CAPTURE_CACHE:-~/.cache/randlidar}/rigolwfm-1.6.0``."""
    base = os.environ.get("RANDLIDAR_CAPTURE_CACHE") or Path.home() / ".cache" / "randlidar"
    return Path(base) / ROOT


def is_complete(target: Path) -> bool:
    """True when ``target``'s stamp names the pinned sdist and lists every member of
    :data:`MEMBERS` with the SHA-256 it has now."""
    try:
        if (target / STAMP).read_text().strip() != SDIST_SHA256:
            return False
        listed = {}
        for line in (target / HASHES).read_text().splitlines():
            digest, member = line.split("  ", 1)
            listed[member] = digest
        return (set(listed) == set(MEMBERS)
                and all(sha256(target / m) == listed[m] for m in MEMBERS))
    except (OSError, ValueError, UnicodeDecodeError):
        return False


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def download(folder: Path) -> Path:
    """``pip download`` the sdist into ``folder``; raises ``RuntimeError`` with pip's last
    error line."""
    cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", ":all:",
           "--quiet", "--disable-pip-version-check", "--retries", "1", "--timeout", "20",
           "-d", str(folder), f"{PACKAGE}=={VERSION}"]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    sdist = folder / SDIST
    if done.returncode != 0 or not sdist.is_file():
        errors = [line.strip() for line in done.stderr.splitlines()
                  if line.strip() and "is ignored" not in line]
        raise RuntimeError(errors[-1] if errors else f"pip exited {done.returncode}")
    return sdist


def extract(sdist: Path, target: Path) -> None:
    """Extract :data:`MEMBERS` of ``sdist`` into ``target`` (replaced as a whole)."""
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=target.parent))
    try:
        with tarfile.open(sdist, "r:gz") as tar:
            for member in MEMBERS:
                info = tar.getmember(f"{ROOT}/{member}")
                if not info.isfile():
                    raise RuntimeError(f"{member} is not a regular file in {SDIST}")
                out = staging / member
                out.parent.mkdir(parents=True, exist_ok=True)
                with tar.extractfile(info) as src, out.open("wb") as dst:
                    shutil.copyfileobj(src, dst)
                    dst.flush()
                    os.fsync(dst.fileno())
        (staging / HASHES).write_text("".join(f"{sha256(staging / m)}  {m}\n"
                                              for m in MEMBERS))
        (staging / STAMP).write_text(SDIST_SHA256 + "\n")
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


@contextlib.contextmanager
def _locked(target: Path):
    """Hold an exclusive lock on ``target``'s lock file (a no-op without ``fcntl``)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with (target.parent / f"{target.name}.lock").open("a") as fh:
        if fcntl is not None:
            fcntl.flock(fh, fcntl.LOCK_EX)
        yield


def fetch(target: Path) -> str:
    """Make ``target`` complete; returns the one line to print."""
    with _locked(target):
        return _fetch(target)


def _fetch(target: Path) -> str:
    if is_complete(target):
        return f"fetch_captures: {len(MEMBERS)} RigolWFM {VERSION} files cached in {target}"
    with tempfile.TemporaryDirectory(prefix="randlidar-fetch-") as tmp:
        sdist = download(Path(tmp))
        got = sha256(sdist)
        if got != SDIST_SHA256:
            raise RuntimeError(f"{SDIST} has SHA-256 {got}, expected {SDIST_SHA256}")
        extract(sdist, target)
    return f"fetch_captures: {len(MEMBERS)} RigolWFM {VERSION} files extracted to {target}"


def main() -> int:
    target = cache_dir()
    try:
        print(fetch(target))
    except (OSError, RuntimeError, KeyError, tarfile.TarError) as exc:
        print(f"fetch_captures: RigolWFM {VERSION} files not fetched ({exc}); the tests on "
              "them will skip", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
