"""Hostile files: every class of damage found by the fuzz campaign of issue 11, one test
each.  A damaged header value is refused in one line (``FormatError`` naming the file),
never by an exception of Python or NumPy, and never after allocating what the file does
not hold."""

from __future__ import annotations

import json
import resource
from pathlib import Path

import h5py
import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.analysis import spectrum as sp
from randlidar_cli.analysis.spectral_features import analyse
from randlidar_cli.errors import FormatError
from randlidar_cli.io import _keysight_bin_layout as lay
from randlidar_cli.results import trace_excerpt
from randlidar_cli.waveform import Instrument, Waveform

ROOT = Path(__file__).parents[1]


def _refused(path: Path, match: str, **options) -> str:
    with pytest.raises(FormatError, match=match) as info:
        io.read(path, **options)
    message = str(info.value)
    assert message.startswith(f"{path.name}:") and "\n" not in message
    return message


# ------------------------------------------------------------------------------- CSV
def _csv(path: Path, **header: str) -> Path:
    fields = {"Revision": "0", "Type": "raw", "Points": "4", "Count": "1",
              "XInc": "1.0E-09", "XOrg": "0.0E+00", **header}
    text = "".join(f"{k}:{' ' * 8}{v}\r\n" for k, v in fields.items())
    text += "Data:\r\n" + "".join(f"{i}E-09,{0.1 * i:.2f}\r\n" for i in range(4))
    path.write_text(text, encoding="latin-1")
    return path


@pytest.mark.parametrize("key, value, match", [
    ("Points", "inf", "header Points is not finite"),
    ("Points", "nan", "header Points is not finite"),
    ("Points", "9" * 400, "header Points: '999.* is not a whole number"),
    ("Points", "4.5", "header Points: '4.5' is not a whole number"),
    ("Count", "-inf", "header Count is not finite"),
    ("Count", "1e400", "header Count is not finite"),
    ("Segments", "inf", "header Segments is not finite"),
    ("Segments", "0", "header Segments must be within 1 to 2, got 0"),
    ("XInc", "5e-324", "header XInc 4.941e-324 s is not a plausible sample interval"),
    ("XInc", "nan", "header XInc is not finite"),
    ("XOrg", "1e300", "header XOrg must be within -1e\\+09 to 1e\\+09"),
    ("Max Bandwidth", "inf", "header Max Bandwidth is not finite"),
])
def test_csv_header_values_are_checked(tmp_path: Path, key: str, value: str, match: str) -> None:
    _refused(_csv(tmp_path / "c.csv", **{key: value}), match)


def test_csv_good_header_still_reads(tmp_path: Path) -> None:
    w = io.read(_csv(tmp_path / "c.csv", Points="4.0E+00"))["Channel 1"]
    assert w.points == 4 and w.dt == 1e-9 and w.count == 1


# ------------------------------------------------------------------------------- HDF5
def _h5(path: Path, attrs: dict | None = None, data=None, **dataset) -> Path:
    with h5py.File(path, "w") as fh:
        fh["FileType/KeysightH5FileType"] = np.array(b"Keysight Waveform", dtype="S40")
        group = fh.create_group("Waveforms/Channel 1")
        group.attrs.update({"XInc": 1e-10, "XOrg": 0.0, "YInc": 0.5, "YOrg": 0.0,
                            "WaveformType": np.int16(1), "Count": np.int32(1),
                            **(attrs or {})})
        if data is None:
            data = np.arange(8, dtype=np.int16)
        if isinstance(data, np.ndarray):
            group.create_dataset("Channel 1Data", data=data, **dataset)
        else:  # declared shape and dtype, no data written
            group.create_dataset("Channel 1Data", shape=data[0], dtype=data[1], **dataset)
    return path


@pytest.mark.parametrize("attr, value, match", [
    ("XInc", np.zeros(0), "Channel 1: attribute XInc holds 0 values, expected one"),
    ("XInc", np.float64(5e-324), "XInc 4.941e-324 s is not a plausible sample interval"),
    ("WaveformType", np.float64(np.inf), "WaveformType: inf is not a whole number"),
    ("WaveformType", np.float64(np.nan), "WaveformType: nan is not a whole number"),
    ("Count", np.float64(1e300), "Count must be within"),
    ("Count", np.zeros(3), "Count holds 3 values"),
    ("MaxBandwidth", np.float64(np.nan), "MaxBandwidth is not finite"),
    ("YInc", np.bytes_(b"x"), "YInc: b'x' is not a number"),
    ("YUnits", np.int32(7), "YUnits 7 is not text"),
])
def test_h5_attributes_are_checked(tmp_path: Path, attr: str, value, match: str) -> None:
    _refused(_h5(tmp_path / "a.h5", {attr: value}), match)


def test_h5_dataset_declaring_more_than_the_file_stores(tmp_path: Path) -> None:
    """A 4 GiB dataset with no storage allocated: refused before any allocation."""
    path = _h5(tmp_path / "big.h5", data=((2**31,), np.int16))
    assert path.stat().st_size < 100_000
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, hard))  # 4 GiB could not be allocated
    try:
        message = _refused(path, "declares 4294967296 bytes of samples but the file stores 0")
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
    assert "Channel 1Data" in message


def test_h5_chunked_partly_written_dataset_is_refused(tmp_path: Path) -> None:
    path = _h5(tmp_path / "c.h5", data=((1 << 20,), np.float32), chunks=(1024,))
    with h5py.File(path, "r+") as fh:
        fh["Waveforms/Channel 1/Channel 1Data"][:1024] = 1.0  # one chunk of 1024
    _refused(path, "declares 4194304 bytes of samples but the file stores 4096")


def test_h5_compressed_dataset_within_deflate_ratio_reads(tmp_path: Path) -> None:
    data = np.zeros(1 << 16, np.float32)  # 256 kB of zeros: gzip stores a few hundred bytes
    path = _h5(tmp_path / "z.h5", data=data, compression="gzip", chunks=(1 << 16,))
    w = io.read(path)["Channel 1"]
    assert w.points == 1 << 16 and not np.any(w.samples)


def _matlab(path: Path, units_codes: np.ndarray) -> Path:
    with h5py.File(path, "w", userblock_size=512) as fh:
        g = fh.create_group("Channel_1")
        g.attrs["MATLAB_class"] = np.bytes_(b"struct")
        g["Data"] = np.arange(6, dtype=np.int16).reshape(6, 1)
        for k, v in {"XInc": 1e-9, "XOrg": 0.0, "YInc": 1.0, "YOrg": 0.0}.items():
            g[k] = np.array([[v]])
        g["YUnits"] = units_codes
    return path


def test_matlab_char_codes_beyond_unicode(tmp_path: Path) -> None:
    path = _matlab(tmp_path / "m.mat", np.array([[86], [2**31 + 5]], dtype=np.uint64))
    _refused(path, "YUnits holds character codes outside 0..65535")
    good = _matlab(tmp_path / "g.mat", np.array([[ord(c)] for c in "Volt"], dtype=np.uint16))
    assert io.read(good)["Channel 1"].y_units == "V"


def test_matlab_empty_field(tmp_path: Path) -> None:
    path = _matlab(tmp_path / "e.mat", np.array([[86]], dtype=np.uint16))
    with h5py.File(path, "r+") as fh:
        del fh["Channel_1/XInc"]
        fh["Channel_1/XInc"] = np.zeros((0, 1))
    _refused(path, "Channel 1: field XInc is not one number")


# ------------------------------------------------------------------------------- .npy
def _npy(tmp_path: Path, meta: str | dict) -> Path:
    path = tmp_path / "x.npy"
    np.save(path, np.arange(16, dtype=np.float32))
    text = meta if isinstance(meta, str) else json.dumps(meta)
    (tmp_path / "x.npy.json").write_text(text)
    return path


@pytest.mark.parametrize("meta, match", [
    ("[" * 100000, "x.npy.json: damaged sidecar"),
    ('{"dt_s": 1e-9, "count": ' + "7" * 5000 + "}", "x.npy.json: damaged sidecar"),
    ({"dt_s": 1e-9, "count": 1e300}, "sidecar count must be within"),
    ({"dt_s": 1e-9, "count": float("inf")}, "sidecar count: inf is not a whole number"),
    ({"dt_s": 5e-324}, "sidecar dt_s: sample interval 4.941e-324 s is not a plausible"),
    ({"dt_s": "x"}, "sidecar dt_s: sample interval: 'x' is not a number"),
    ({"dt_s": [1e-9]}, "is not a number"),
    ({"dt_s": 1e-9, "label": 5}, "sidecar label 5 is not text"),
    ({"dt_s": 1e-9, "instrument": [1]}, "sidecar instrument is not a JSON object"),
    ({"dt_s": 1e-9, "instrument": {"bandwidth_hz": "x"}}, "bandwidth_hz: 'x' is not a number"),
    ({"dt_s": 1e-9, "time_tags_s": 3}, "time_tags_s has no list of values"),
])
def test_npy_sidecar_values_are_checked(tmp_path: Path, meta, match: str) -> None:
    with pytest.raises(FormatError, match=match) as info:
        io.read(_npy(tmp_path, meta))
    assert str(info.value).startswith("x.npy.json: ")


@pytest.mark.parametrize("header", [
    b"{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }'''",  # tokenizer error
    b"{'descr': '<f4', 'fortran_order': False, 'shape': (" + b"(" * 3000 + b"4,), }",
    b"{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,), }",
    b"{'descr': [('a', '<f4')] * 2, 'fortran_order': False, 'shape': (4,), }",
])
def test_npy_corrupt_header(tmp_path: Path, header: bytes) -> None:
    body = header.ljust(118 - 1) + b"\n"
    path = tmp_path / "h.npy"
    path.write_bytes(b"\x93NUMPY\x01\x00" + len(body).to_bytes(2, "little") + body
                     + bytes(64))
    _refused(path, "h.npy: (damaged or unsupported .npy file|the array needs bytes)", dt=1e-9)


def test_npy_dt_option_is_checked(tmp_path: Path) -> None:
    path = tmp_path / "y.npy"
    np.save(path, np.arange(16, dtype=np.float32))
    _refused(path, "dt= 4.941e-324 s is not a plausible sample interval", dt=5e-324)


# ------------------------------------------------------------------------------- .bin
def _bin(tmp_path: Path, **changes) -> Path:
    path = io.write(Waveform(raw=np.arange(64, dtype=np.float32), dt=1e-9), tmp_path / "b.bin")
    data = bytearray(path.read_bytes())
    header = lay.unpack_record_header(bytes(data[12:12 + 140]))
    fields = {**header.__dict__, **changes}
    data[12:12 + 140] = lay.pack_record_header(lay.RecordHeader(**fields))
    path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize("field, value, match", [
    ("x_increment", 5e-324, "sample interval 4.941e-324 s is not a plausible"),
    ("x_increment", float("nan"), "sample interval is not finite"),
    ("x_origin", float("inf"), "time of the first sample is not finite"),
    ("time_tag", float("nan"), "time tag is not finite"),
])
def test_bin_header_values_are_checked(tmp_path: Path, field: str, value: float,
                                       match: str) -> None:
    _refused(_bin(tmp_path, **{field: value}), match)


# ------------------------------------------------------------------- analyses at the edge
def test_denormal_dt_in_library_code_does_not_overflow() -> None:
    """A Waveform built in a notebook with dt = 5e-324: no OverflowError on the way."""
    w = Waveform(raw=np.arange(64, dtype=np.float32), dt=5e-324)
    assert trace_excerpt(w).values.size == 64
    assert sp.segment_length(1e6, 5e-324) == 2**62
    with pytest.raises(Exception, match="needs 4611686018427387904-sample segments"):
        sp.averaged_spectrum(w, 1e6)


@pytest.mark.parametrize("path, rbw, truth_fsr", [
    (ROOT / "sample_data/single/single.bin", 24e6, 375e6),  # truth.json laser.fsr_hz
    (ROOT.parent / "shared/real_captures/keysight-dsox1102g/agilent_3.bin", 6e6, None),
])
def test_spectrum_where_no_spacing_beats_chance(path: Path, rbw: float, truth_fsr) -> None:
    """Every candidate comb spacing with negative excess used to raise IndexError."""
    if not path.exists():
        pytest.skip(f"{path} absent")
    for w in io.read(path).waveforms:
        fig = analyse(sp.averaged_spectrum(w, rbw))
        assert fig.fsr is None or truth_fsr is not None and abs(fig.fsr / truth_fsr - 1) < 0.02
        assert fig.comb_power_fraction is None or 0 <= fig.comb_power_fraction <= 1


# ------------------------------------------------------------------ resident memory
def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_streaming_passes_give_mapped_pages_back(tmp_path: Path) -> None:
    """ru_maxrss counts the mapped pages a pass touches: streaming passes release them."""
    path = tmp_path / "big.npy"
    out = np.lib.format.open_memmap(path, "w+", np.float32, (16 << 20,))  # 64 MiB
    out[:] = np.float32(1.0)
    out[-1] = np.nan
    out.flush()
    del out
    w = io.read(path, dt=1e-9)["Channel 1"]
    before = _rss_mb()
    assert w.nonfinite() == ((16 << 20) - 1,)  # reads every sample
    assert _rss_mb() - before < 24
    clean = _without_last(io.read(path, dt=1e-9)["Channel 1"])
    from dataclasses import replace

    with pytest.raises(Exception, match="constant samples"):  # warm-up: imports, buffers
        sp.averaged_spectrum(replace(clean, raw=clean.raw[:1 << 20]), nperseg=1 << 16,
                             workers=1)
    spectrum_before = _rss_mb()
    with pytest.raises(Exception, match="constant samples"):  # every sample is 1.0
        sp.averaged_spectrum(clean, nperseg=1 << 16, workers=1)
    assert _rss_mb() - spectrum_before < 24  # 64 MiB were read
    for ext in (".bin", ".h5", ".npy"):  # writers and their read-back check stream too
        source = _without_last(io.read(path, dt=1e-9)["Channel 1"])
        before = _rss_mb()
        io.write(source, tmp_path / f"copy{ext}")
        assert _rss_mb() - before < 24, ext
        for p in tmp_path.glob("copy*"):
            p.unlink()
    control = io.read(path, dt=1e-9)["Channel 1"]
    touched = _rss_mb()
    float(np.sum(control.raw[:-1], dtype=np.float64))  # not streaming: pages stay
    assert _rss_mb() - touched > 48  # the measurement sees mapped pages


def _without_last(w: Waveform) -> Waveform:
    """The record without its last (NaN) sample, still memory-mapped."""
    from dataclasses import replace

    return replace(w, raw=w.raw[:-1])


# ------------------------------------------------------------------ writers' metadata
@pytest.mark.parametrize("change, match", [
    ({"count": 2**40}, "count 1099511627776 does not fit 32 bits"),
    ({"label": ""}, "a label must be non-empty text"),
    ({"label": "a\ud800"}, "holds control characters or unpaired surrogates"),
    ({"label": "tab\there"}, "holds control characters"),
    ({"instrument": Instrument(model=5)}, "model 5 is not text"),
    ({"instrument": Instrument(bandwidth_hz="x")}, "bandwidth 'x' is not a finite"),
    ({"instrument": Instrument(bandwidth_hz=float("nan"))}, "bandwidth nan is not a finite"),
    ({"instrument": Instrument(model="Ω-scope")}, "model 'Ω-scope' is not Latin-1 text"),
    ({"count": 1.5}, "count 1.5 is not a whole number"),
])
def test_h5_writer_refuses_metadata_it_cannot_store(tmp_path: Path, change: dict,
                                                    match: str) -> None:
    from dataclasses import replace

    w = replace(Waveform(raw=np.arange(8, dtype=np.float32), dt=1e-9), **change)
    target = tmp_path / "w.h5"
    with pytest.raises(FormatError, match=match) as info:
        io.write(w, target)
    assert str(info.value).startswith("w.h5: ") and not target.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left


# ------------------------------------------------------------------ damaged results
def _results(tmp_path: Path) -> Path:
    from randlidar_cli import results

    path = tmp_path / "r.h5"
    results.append(path, results.Result("spectrum", {"fsr_hz": 3.75e8},
                                        {"psd": np.ones(16)}), argv=["randlidar"])
    return path


@pytest.mark.parametrize("damage, match", [
    (lambda g: g.attrs.__setitem__("summary_json", "[" * 100000), "summary_json is not JSON"),
    (lambda g: g.attrs.__setitem__("summary_json", "7" * 5000), "summary_json is not JSON"),
    (lambda g: g.attrs.__setitem__("summary_json", "[1, 2]"), "summary_json is not a JSON dict"),
    (lambda g: g.attrs.__setitem__("sequence", np.float64(np.inf)), "sequence is not a whole"),
    (lambda g: g.attrs.__setitem__("sequence", np.zeros(0)), "sequence is not a whole"),
    (lambda g: g.attrs.__setitem__("kind", np.int32(3)), "attribute kind is not text"),
    (lambda g: g.attrs.__setitem__("inputs_json", '[1]'), "inputs_json is not a list of obj"),
    (lambda g: g["psd"].attrs.__setitem__("axis_step", np.float64(np.nan)),
     "axis_step is not a finite number"),
    (lambda g: (g.__delitem__("psd"), g.create_dataset("psd", shape=(2**40,), dtype="f8")),
     "psd declares 8796093022208 bytes but the file stores 0"),
    (lambda g: g.__setitem__("tables", np.arange(3)), "tables is not a group"),
])
def test_damaged_results_file_is_one_line(tmp_path: Path, damage, match: str) -> None:
    from randlidar_cli import results
    from randlidar_cli.errors import ResultsError

    path = _results(tmp_path)
    with h5py.File(path, "r+") as fh:
        damage(next(iter(fh["spectrum"].values())))
    with pytest.raises(ResultsError, match=match) as info:
        results.load(path)
    assert str(info.value).startswith("r.h5: damaged results") and "\n" not in str(info.value)


def test_damaged_sequence_counter_does_not_collide(tmp_path: Path) -> None:
    from randlidar_cli import results

    path = _results(tmp_path)
    with h5py.File(path, "r+") as fh:
        fh.attrs["next_sequence"] = np.float64(np.nan)
    results.append(path, results.Result("spectrum", {"fsr_hz": 1.0}), argv=["randlidar"])
    assert [r.sequence for r in results.load(path)] == [0, 1]
