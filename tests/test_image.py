"""``randlidar image``: layout, gridding, batched ranging, outputs (analytic captures).

The captures here are made in the test, not by our simulator: band-limited Gaussian noise
as the reference, the echo the same noise delayed by ``2 D / c`` (an exact FFT shift) plus
white noise, so every channel's true distance is known by construction.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.analysis.imagegrid import grid_channels
from randlidar_cli.analysis.ranging import range_pair
from randlidar_cli.api.image import image as api_image
from randlidar_cli.cli import cli
from randlidar_cli.errors import DataError, FormatError
from randlidar_cli.io.layout import Layout, layout_csv, parse_layout
from randlidar_cli.waveform import Waveform

C = 299_792_458.0
FS = 128e9
WINDOW = 50e-9
FRAMES = 4


def _noise(rng, n, pad=2048):
    f = np.fft.rfftfreq(n + pad, 1 / FS)
    spec = np.fft.rfft(rng.standard_normal(n + pad)) / (1 + 1j * f / 1.5e9)
    return f, spec, pad


def _delayed(f, spec, pad, n, distance):
    return np.fft.irfft(spec * np.exp(-4j * np.pi * f * distance / C), n + pad)[pad:]


def make_capture(folder, distances, *, second=None, snr=2.0, seed=0, coords=None):
    """Records S<k>/R<k>; distances[k] None: no echo (noise only).  second: {k: (D, a)}."""
    rng = np.random.default_rng(seed)
    n = round(FRAMES * WINDOW * FS)
    records = []
    for k, d in enumerate(distances, 1):
        f, spec, pad = _noise(rng, n)
        r = np.fft.irfft(spec, n + pad)[pad:]
        s = np.zeros(n) if d is None else _delayed(f, spec, pad, n, d)
        if second and k - 1 in second:
            d2, a = second[k - 1]
            s = s + a * _delayed(f, spec, pad, n, d2)
        s = s + r.std() / snr * rng.standard_normal(n)
        records += [Waveform(s.astype(np.float32), 1 / FS, label=f"S{k}"),
                    Waveform(r.astype(np.float32), 1 / FS, label=f"R{k}")]
    path = folder / "cap.h5"
    io.write(records, path, force=True)
    if coords is None:
        coords = [[0.6e-3 * (i % 4), 0.6e-3 * (i // 4)] for i in range(len(distances))]
    names = tuple(str(k) for k in range(1, len(distances) + 1))
    layout = Layout(names, tuple("S" + c for c in names), tuple("R" + c for c in names),
                    np.asarray(coords, float), "xy")
    (folder / "layout.csv").write_text(layout_csv(layout))
    return path, folder / "layout.csv"


def image(paths, layout, *, window_s=None, **options):
    """The :class:`ImageResult` of ``rl.image`` (analysis keywords as the tests use them)."""
    return api_image(paths, layout, window=window_s, **options).details


DISTANCES = [0.20 + 0.013 * k for k in range(11)] + [None]   # 4 x 3 grid, last: no echo


@pytest.fixture(scope="module")
def analytic(tmp_path_factory):
    folder = tmp_path_factory.mktemp("image")
    path, layout = make_capture(folder, DISTANCES, second={5: (0.80, 0.8)})
    return folder, path, layout


# ----------------------------------------------------------------------------- layout
def test_layout_forms_and_errors():
    lay = parse_layout("# spots\nchannel,x_m,y_m\n1,0,0\n2,0.0006,0\n")
    assert lay.pairs == [("S1", "R1"), ("S2", "R2")] and lay.kind == "xy"
    lay = parse_layout("channel,azimuth_rad,elevation_rad\nSa:Ra,0.01,-0.02\n")
    assert lay.pairs == [("Sa", "Ra")] and lay.kind == "angle"
    assert lay.coords.tolist() == [[0.01, -0.02]]
    lay = parse_layout("signal,reference,x_m,y_m\nChannel 2,Channel 1,0,0\n")
    assert lay.pairs == [("Channel 2", "Channel 1")]
    assert parse_layout(layout_csv(lay)).pairs == lay.pairs
    for text, words in [("channel,x_m\n1,0\n", "x_m,y_m"), ("channel,x_m,y_m\n1,a,0\n",
                        "line 2: x_m 'a'"), ("channel,x_m,y_m\n1,0,0\n1,1,1\n", "twice"),
                        ("channel,x_m,y_m\nfoo,0,0\n", "neither"),
                        ("channel,x_m,y_m\n1,nan,0\n", "finite")]:
        with pytest.raises(FormatError, match=words):
            parse_layout(text, "lay.csv")


# ----------------------------------------------------------------------------- gridding
def test_regular_grid_with_holes_is_exact():
    """A 7 x 5 lattice (pitch 0.6 x 0.5 mm, offset origin) with 6 channels missing: each
    channel lands on its own pixel and a plane z = a + b x + c y is reproduced exactly."""
    rng = np.random.default_rng(3)
    i, j = np.meshgrid(np.arange(7), np.arange(5), indexing="ij")
    keep = rng.permutation(35)[:29]
    x = 1.3e-3 + 0.6e-3 * i.ravel()[keep] + rng.uniform(-1e-6, 1e-6, 29)  # 0.2 % jitter
    y = -2e-3 + 0.5e-3 * j.ravel()[keep]
    grid = grid_channels(np.column_stack([x, y]))
    assert grid.regular and grid.shape == (5, 7)
    assert np.array_equal(grid.ix, i.ravel()[keep]) and np.array_equal(grid.iy, j.ravel()[keep])
    np.testing.assert_allclose(grid.x, 1.3e-3 + 0.6e-3 * np.arange(7), atol=2e-6)
    z = 0.3 + 20 * x - 10 * y
    img = grid.image(z)
    assert np.isnan(img).sum() == 6
    np.testing.assert_allclose(img[grid.iy, grid.ix], z)
    assert "6 pixels without a channel" in grid.method
    frames = grid.image(np.column_stack([z, 2 * z]))        # (channels, frames)
    assert frames.shape == (2, 5, 7)
    np.testing.assert_allclose(frames[1][grid.iy, grid.ix], 2 * z)


def test_scattered_channels_are_binned_by_cell_mean():
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 5e-3, (60, 2))
    grid = grid_channels(xy)
    assert not grid.regular and "binned" in grid.method
    values = rng.normal(size=60)
    img = grid.image(values)
    pitch = grid.x[1] - grid.x[0]
    for cy in range(img.shape[0]):                    # independent bin-by-hand check
        for cx in range(img.shape[1]):
            inside = ((np.abs(xy[:, 0] - grid.x[cx]) <= pitch / 2 + 1e-15)
                      & (np.abs(xy[:, 1] - grid.y[cy]) <= pitch / 2 + 1e-15))
            if inside.any():
                assert img[cy, cx] == pytest.approx(values[inside].mean())
            else:
                assert np.isnan(img[cy, cx])
    with pytest.raises(DataError, match="share the position"):
        grid_channels(np.array([[0, 0], [1, 1], [0, 0]], float))


# ----------------------------------------------------------------------------- ranging
def test_image_distances_against_construction(analytic):
    folder, path, layout = analytic
    res = image([path], layout, window_s=WINDOW, max_targets=2)
    truth = np.array([np.nan if d is None else d for d in DISTANCES])
    st = res.stats
    assert st["detected"].tolist() == [d is not None for d in DISTANCES]
    err = st["distance_m"][:-1] - truth[:-1]
    assert np.max(np.abs(err)) < 0.2e-3, err
    assert np.all(np.isnan(res.frames.distance_m[-1]))       # undetected: NaN
    imgs = res.images()
    assert imgs["distance_m"].shape == (FRAMES, 3, 4)
    assert np.isnan(imgs["distance_m"][:, 2, 3]).all() and np.isnan(res.depth()[2, 3])
    np.testing.assert_allclose(res.depth().ravel()[:-1], st["distance_m"][:-1])
    # the mixed channel (second echo at 0.80 m, 0.8 of the first): flagged, where it is
    assert st["second_target"].tolist() == [k == 5 for k in range(12)]
    assert st["second_distance_m"][5] == pytest.approx(0.80, abs=1e-3)


def test_batched_equals_range_pair(analytic):
    """The batch of channels gives every frame exactly what range_pair gives per pair."""
    _, path, layout = analytic
    res = image([path], layout, window_s=WINDOW, batch_bytes=1)  # batches of one pair
    res2 = image([path], layout, window_s=WINDOW)                # one batch
    # batches in two forked worker processes (threads without fork): the same numbers
    res3 = image([path], layout, window_s=WINDOW, batch_bytes=1, threads=2)
    for key in ("distance_m", "psl_db", "lag_s", "fwhm_s", "detected", "start_s"):
        np.testing.assert_array_equal(getattr(res3.frames, key), getattr(res2.frames, key))
    assert res3.frames.targets_m == res2.frames.targets_m
    cap = io.read(path)
    for k in (0, 5, 11):
        s, r = cap.get(f"S{k + 1}"), cap.get(f"R{k + 1}")
        one = range_pair(s.samples, r.samples, s.dt, window_s=WINDOW)
        table = one.window_table
        np.testing.assert_array_equal(res2.frames.psl_db[k], table["psl_db"])
        np.testing.assert_array_equal(res.frames.psl_db[k], table["psl_db"])
        det = table["detected"]
        np.testing.assert_array_equal(res2.frames.distance_m[k][det], table["distance_m"][det])


def test_two_captures_are_consecutive_frames(analytic, tmp_path):
    _, path, layout = analytic
    res = image([path, path], layout, window_s=WINDOW)
    assert res.frames.psl_db.shape == (12, 2 * FRAMES)
    assert res.frame_capture.tolist() == [0] * FRAMES + [1] * FRAMES
    np.testing.assert_array_equal(res.frames.psl_db[:, :FRAMES], res.frames.psl_db[:, FRAMES:])


def test_missing_record_names_file_and_label(analytic, tmp_path):
    _, path, _ = analytic
    bad = tmp_path / "lay.csv"
    bad.write_text("channel,x_m,y_m\n1,0,0\n99,1,0\n")
    with pytest.raises(DataError, match="cap.h5: no record 'S99'"):
        image([path], bad, window_s=WINDOW)


def test_angle_layout_points():
    """Points of an angle layout: x = D cos(el) sin(az), y = D sin(el), z = D cos(el) cos(az)."""
    from randlidar_cli.analysis.image import ChannelFrames
    from randlidar_cli.analysis.image_result import ImageResult

    lay = Layout(("1", "2"), ("S1", "S2"), ("R1", "R2"),
                 np.array([[0.1, 0.0], [0.0, -0.2]]), "angle")
    d = np.array([[2.0, np.nan], [3.0, 4.0]])
    frames = ChannelFrames(d, np.array([[9.0, 1.0], [8.0, 7.0]]), np.isfinite(d), d, d,
                           np.zeros(2), [[2.0], [3.0]], [[9.0], [8.0]], 1e-11)
    res = ImageResult(lay, grid_channels(lay.coords), frames, {}, [], np.zeros(2, int))
    p = res.points()
    assert p["channel"].tolist() == [1, 2, 2] and p["frame"].tolist() == [0, 0, 1]
    np.testing.assert_allclose(p["x_m"], [2 * np.sin(0.1), 0, 0], atol=1e-15)
    np.testing.assert_allclose(p["y_m"], [0, 3 * np.sin(-0.2), 4 * np.sin(-0.2)])
    np.testing.assert_allclose(p["z_m"], [2 * np.cos(0.1), 3 * np.cos(-0.2), 4 * np.cos(-0.2)])
    np.testing.assert_allclose(np.sqrt(p["x_m"] ** 2 + p["y_m"] ** 2 + p["z_m"] ** 2),
                               [2, 3, 4])


# ----------------------------------------------------------------------------- command
def _run(args):
    from click.testing import CliRunner

    return CliRunner().invoke(cli, args, catch_exceptions=False)


def test_command_outputs(analytic, tmp_path):
    import h5py
    import laspy
    import plyfile

    _, path, layout = analytic
    out = tmp_path / "r.h5"
    args = [str(path), "--layout", str(layout), "--window", "50ns"]
    res = _run(["image", *args, "-o", str(out), "--depth", str(tmp_path / "d.png"),
                "--cloud", str(tmp_path / "p.las"), "--json"])
    assert res.exit_code == 0, res.output
    lines = [json.loads(x) for x in res.stdout.splitlines()]
    assert len(lines) == FRAMES and all(x["detected_channels"] == 11 for x in lines)
    with h5py.File(out) as fh:
        (name,) = list(fh["image"])
        g = fh["image"][name]
        assert g["distance_m"].shape == (FRAMES, 3, 4) and g["distance_m"].attrs["unit"] == "m"
        assert np.isnan(g["distance_m"][:, 2, 3]).all()
        assert g["tables/layout/signal"][()].tolist()[:2] == [b"S1", b"S2"]
        assert g["tables/channels/detected"][()].sum() == 11
        assert json.loads(g.attrs["inputs_json"])[0]["sha256"]
    assert (tmp_path / "d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same points through three writers and two independent readers
    for ext in ("ply", "csv"):
        assert _run(["image", *args, "--cloud", str(tmp_path / f"p.{ext}")]).exit_code == 0
    las = laspy.read(tmp_path / "p.las")
    ply = plyfile.PlyData.read(str(tmp_path / "p.ply"))["vertex"]
    csv = np.genfromtxt(tmp_path / "p.csv", delimiter=",", names=True)
    assert len(las.points) == len(ply) == len(csv) == 11 * FRAMES
    np.testing.assert_array_equal(ply["z"], csv["z_m"])
    np.testing.assert_allclose(np.asarray(las.z), ply["z"], atol=0.51e-7)
    np.testing.assert_allclose(np.asarray(las.x), ply["x"], atol=0.51e-7)
    np.testing.assert_array_equal(np.asarray(las.psl_db), ply["psl_db"])
    np.testing.assert_array_equal(np.asarray(las.frame), ply["frame"])
    np.testing.assert_array_equal(ply["channel"], csv["channel"])
    # the points are the detected frames' distances (the stored per-channel table)
    with h5py.File(out) as fh:
        d = fh["image"][name]["channel_distance_m"][()]
    np.testing.assert_array_equal(np.sort(ply["z"]), np.sort(d[np.isfinite(d)]))


def test_command_refuses_and_explains(analytic, tmp_path, capsys):
    from randlidar_cli.cli import main

    _, path, layout = analytic
    existing = tmp_path / "p.ply"
    existing.write_text("mine")

    def fails(*extra):
        with pytest.raises(SystemExit) as stop:
            main(["image", str(path), "--layout", str(layout), *map(str, extra)])
        err = capsys.readouterr().err
        assert stop.value.code == 1 and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
        return err

    assert "p.ply: exists already" in fails("--cloud", existing)
    assert "must end in .las" in fails("--cloud", tmp_path / "p.xyz")
    assert "must end in .png" in fails("--depth", tmp_path / "d.jpg")
    assert existing.read_text() == "mine"
    missing = tmp_path / "none.csv"  # a missing path: usage error (2), named in full
    with pytest.raises(SystemExit) as stop:
        main(["image", str(path), "--layout", str(missing)])
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert err.strip() == f"randlidar: error: {missing}: no such layout file"


def test_public_api_and_pickling(analytic, tmp_path):
    """rl.image is what the command runs; the per-capture unit of work and the result
    pickle (a Dask worker returns them)."""
    import pickle

    import randlidar_cli as rl
    from randlidar_cli.api.image import capture_frames

    _, path, layout = analytic
    res = rl.image(path, layout, window=WINDOW)
    back = pickle.loads(pickle.dumps(res))
    assert back.summary() == res.summary() and back.kind == "image"
    np.testing.assert_array_equal(back.depth(), res.depth())
    unit = capture_frames(path, pairs=[("S1", "R1"), ("S2", "R2")],
                          options={"window_s": WINDOW})
    again = pickle.loads(pickle.dumps(unit))
    np.testing.assert_array_equal(again.distance_m, res.details.frames.distance_m[:2])
    group = res.save(tmp_path / "r.h5")
    assert group.startswith("/image/")
    assert res.write_cloud(tmp_path / "p.csv").exists()
    assert res.draw_depth(tmp_path / "d.svg").read_text().lstrip().startswith("<?xml")


def test_constant_channel_is_named(tmp_path):
    """A dead channel (constant samples) in the middle of a batch: one line naming it."""
    path, layout = make_capture(tmp_path, [0.2, 0.3, 0.4])
    cap = io.read(path)
    records = [w if w.label != "S2" else Waveform(np.full(w.points, 0.5, np.float32), w.dt,
                                                  label="S2") for w in cap.waveforms]
    io.write(records, tmp_path / "dead.h5")
    with pytest.raises(DataError, match=r"^dead.h5: S2/R2: signal.*no variance"):
        image([tmp_path / "dead.h5"], layout, window_s=WINDOW)


def test_command_tsv_is_one_row_per_channel(analytic):
    _, path, layout = analytic
    res = _run(["image", str(path), "--layout", str(layout), "--window", "50ns", "--tsv"])
    assert res.exit_code == 0
    rows = [line.split("\t") for line in res.stdout.strip().splitlines()]
    assert rows[0][:3] == ["channel", "signal", "reference"] and len(rows) == 1 + 12
    d = [float(r[rows[0].index("distance_m")] or "nan") for r in rows[1:]]
    np.testing.assert_allclose(d[:-1], [x for x in DISTANCES if x is not None], atol=2e-4)
    assert rows[-1][rows[0].index("detected")] == "false"
