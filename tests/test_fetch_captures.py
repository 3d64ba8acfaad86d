"""scripts/fetch_captures.py: a damaged, half or concurrent cache is never trusted.

The sdist is a small tarball built here (``download`` replaced), so no network is used.
"""

from __future__ import annotations

import hashlib
import io
import tarfile
import threading
import time

import pytest

from tests.conftest import fetch_script


@pytest.fixture
def fc(tmp_path, monkeypatch):
    """The script, pinned to a two-member sdist built in ``tmp_path``."""
    module = fetch_script()
    members = {"LICENSE.txt": b"BSD-3-Clause\n", "tests/files/a.bin": bytes(range(256)) * 40}
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(f"{module.ROOT}/{name}")
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    sdist = buffer.getvalue()
    calls = []

    def download(folder):
        calls.append(folder)
        time.sleep(module.delay)  # a slow network: concurrent runs overlap
        (folder / module.SDIST).write_bytes(sdist)
        return folder / module.SDIST

    monkeypatch.setattr(module, "MEMBERS", tuple(members))
    monkeypatch.setattr(module, "SDIST_SHA256", hashlib.sha256(sdist).hexdigest())
    monkeypatch.setattr(module, "download", download)
    module.calls, module.members, module.delay = calls, members, 0.0
    return module


def test_fetch_extracts_every_member_and_then_uses_the_cache(fc, tmp_path):
    target = tmp_path / "cache" / fc.ROOT
    assert "extracted" in fc.fetch(target)
    for name, data in fc.members.items():
        assert (target / name).read_bytes() == data
    assert "cached" in fc.fetch(target) and len(fc.calls) == 1
    assert not [p for p in target.parent.iterdir() if p.name.startswith(".staging-")]


@pytest.mark.parametrize("damage", ["flip", "truncate", "delete", "stamp"])
def test_a_damaged_cache_is_not_complete_and_is_fetched_again(fc, tmp_path, damage):
    target = tmp_path / "cache" / fc.ROOT
    fc.fetch(target)
    member = target / "tests/files/a.bin"
    data = bytearray(member.read_bytes())
    if damage == "flip":  # same size, one bit changed: was trusted (existence only)
        data[1000] ^= 0x10
        member.write_bytes(bytes(data))
    elif damage == "truncate":  # an interrupted copy into the cache: was trusted
        member.write_bytes(bytes(data[:100]))
    elif damage == "delete":
        member.unlink()
    else:  # a cache from before the per-file hashes (stamp only)
        (target / fc.HASHES).unlink()
    assert not fc.is_complete(target)
    assert "extracted" in fc.fetch(target) and len(fc.calls) == 2
    assert member.read_bytes() == fc.members["tests/files/a.bin"]
    assert fc.is_complete(target)


def test_concurrent_runs_fetch_once(fc, tmp_path):
    target = tmp_path / "cache" / fc.ROOT
    fc.delay = 0.3
    lines = []
    threads = [threading.Thread(target=lambda: lines.append(fc.fetch(target))) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(fc.calls) == 1, lines  # the others waited on the lock, then found the cache
    assert fc.is_complete(target)
