"""Point clouds: LAS/LAZ (through laspy), PLY and CSV, chosen by the file's extension.

The points are columns ``x_m, y_m, z_m`` (metres, float64), ``psl_db`` (float64),
``frame`` and ``channel`` (integers; ``channel`` the layout's number), as
:meth:`randlidar_cli.analysis.image_result.ImageResult.points` gives them.

* **LAS 1.4, point format 6** (what CloudCompare, PDAL and QGIS open): coordinates are
  int32 counts of a scale (``SCALE_M`` = 0.1 µm, offsets at the minima, both in the
  header), so a coordinate is stored to within 0.05 µm and never more; ``psl_db``
  (float64), ``frame`` and ``channel`` (uint32) are LAS extra-bytes dimensions.
  ``.laz`` is the same, compressed by ``lazrs`` (refused in one line when missing).
* **PLY** (binary little-endian): a ``vertex`` element with double ``x, y, z``,
  ``psl_db`` and uint ``frame``, ``channel``: every value stored exactly.
* **CSV**: a header and one row per point, floats in ``repr`` (round-trip exact).

Written through a temporary file and a rename; an existing file is refused unless
``force``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError, RandlidarError

EXTENSIONS = (".las", ".laz", ".ply", ".csv")
#: LAS coordinate resolution (m).
SCALE_M = 1e-7
_COLUMNS = ("x_m", "y_m", "z_m", "psl_db", "frame", "channel")


def write_cloud(points: dict[str, np.ndarray], path: str | Path, *, force: bool = False
                ) -> Path:
    """Write the points to ``path`` in the format its extension names (see module)."""
    from randlidar_cli.atomic import atomic_path

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in EXTENSIONS:
        raise FormatError(path, f"a point cloud must end in {', '.join(EXTENSIONS)}")
    if path.exists() and not force:
        raise FormatError(path, "exists already (use force=True to replace it)")
    missing = [c for c in _COLUMNS if c not in points]
    if missing:
        raise RandlidarError(f"points lack the columns {', '.join(missing)}")
    if suffix in (".las", ".laz"):
        laspy = _laspy(path, suffix)
    with atomic_path(path) as tmp:
        if suffix == ".csv":
            _write_csv(points, tmp)
        elif suffix == ".ply":
            _write_ply(points, tmp)
        else:
            _write_las(points, tmp, laspy, compressed=suffix == ".laz")
    return path


def _laspy(path: Path, suffix: str):
    try:
        import laspy
    except ImportError:
        raise FormatError(path, "LAS/LAZ output needs laspy: pip install "
                                "'randlidar[cloud]'") from None
    if suffix == ".laz":
        try:
            import lazrs  # noqa: F401
        except ImportError:
            raise FormatError(path, "LAZ output needs the lazrs compressor (pip install "
                                    "lazrs); write .las instead") from None
    return laspy


def _write_csv(points: dict, path: Path) -> None:
    lines = [",".join(_COLUMNS)]
    columns = [np.asarray(points[c]) for c in _COLUMNS]
    for row in zip(*[c.tolist() for c in columns], strict=True):
        lines.append(",".join(repr(float(v)) if isinstance(v, float) else str(v)
                              for v in row))
    path.write_text("\n".join(lines) + "\n")


def _ply_dtype() -> np.dtype:
    return np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("psl_db", "<f8"),
                     ("frame", "<u4"), ("channel", "<u4")])


def _write_ply(points: dict, path: Path) -> None:
    dtype = _ply_dtype()
    n = len(points["x_m"])
    table = np.empty(n, dtype=dtype)
    for name, column in zip(dtype.names, _COLUMNS, strict=True):
        table[name] = points[column]
    header = ["ply", "format binary_little_endian 1.0",
              "comment randlidar depth image: metres; psl_db in dB",
              f"element vertex {n}", "property double x", "property double y",
              "property double z", "property double psl_db", "property uint frame",
              "property uint channel", "end_header"]
    with path.open("wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(table.tobytes())


def _write_las(points: dict, path: Path, laspy, *, compressed: bool) -> None:
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.add_extra_dims([laspy.ExtraBytesParams("psl_db", np.float64, "PSL (dB)"),
                           laspy.ExtraBytesParams("frame", np.uint32, "frame index"),
                           laspy.ExtraBytesParams("channel", np.uint32, "layout channel")])
    xyz = np.column_stack([points["x_m"], points["y_m"], points["z_m"]]).astype(np.float64)
    header.scales = np.full(3, SCALE_M)
    header.offsets = xyz.min(axis=0) if len(xyz) else np.zeros(3)
    span = (xyz.max(axis=0) - header.offsets) / SCALE_M if len(xyz) else np.zeros(3)
    if np.any(span > 2 ** 31 - 1):
        raise FormatError(path, f"the points span more than {(2 ** 31 - 1) * SCALE_M:.0f} m,"
                                " beyond LAS int32 coordinates at 0.1 um")
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.psl_db = np.asarray(points["psl_db"], np.float64)
    las.frame = np.asarray(points["frame"], np.uint32)
    las.channel = np.asarray(points["channel"], np.uint32)
    las.write(str(path), do_compress=compressed)
