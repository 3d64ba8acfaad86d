"""The one atomic-write helper and the one JSON encoder."""

import json
import math

import numpy as np
import pytest

from randlidar_cli.atomic import atomic_path, write_bytes, write_text
from randlidar_cli.jsonio import dumps, to_jsonable


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "out.png"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]


def test_write_replaces_and_names_the_sidecar(tmp_path):
    target = tmp_path / "a" / "x.npy"
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"main")
        tmp.with_name(tmp.name + ".json").write_text("{}")
    assert target.read_bytes() == b"main"
    assert (tmp_path / "a" / "x.npy.json").read_text() == "{}"
    write_text(target, "new")
    assert target.read_text() == "new"
    assert write_bytes(tmp_path / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    assert not [p for p in (tmp_path / "a").iterdir() if p.name.startswith(".")]


def test_json_has_no_nan_and_plain_types():
    obj = {"a": np.float32(1.5), "b": [np.nan, -np.inf], 3: np.arange(3, dtype=np.int64),
           "c": (np.bool_(True), None)}
    text = dumps(obj)
    assert json.loads(text) == {"a": 1.5, "b": [None, None], "3": [0, 1, 2],
                                "c": [True, None]}
    assert to_jsonable(float("nan")) is None
    assert not math.isnan(json.loads(dumps([1e-300]))[0])
