"""Bounded reads of HDF5 files we did not write: checked against the file before HDF5 reads.

HDF5 trusts what a file declares.  A damaged file can declare a dataset of terabytes with
no storage (reading it allocates them), an attribute of millions of values, or a global
heap collection (where variable-length strings live) whose object list does not advance:
``libhdf5`` then loops for ever inside the read of one string attribute (a results file
with one object header of its global heap zeroed hangs ``randlidar results``).  Every
read of a file from outside goes through this module, which checks first:

* :func:`attribute`: the declared number of values (at most ``max_points``: the readers
  want scalars) and bytes; a variable-length or reference value only once the file's
  global heap collections are known to be sound (:func:`check_heaps`);
* :func:`dataset` / :func:`check_dataset`: layout (no virtual or external storage), type,
  declared bytes against the bytes the file stores for the dataset (a filtered dataset
  may expand at most :data:`MAX_EXPANSION` times), the storage against the file's size,
  every chunk inside the file, and the heap as for attributes.

A refusal is a :class:`Refused` (a ``ValueError``) whose message names the object; the
readers put the file's name before it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

#: Largest attribute value read, bytes (the readers want scalars and short text).
MAX_ATTRIBUTE_BYTES = 1 << 24
#: Largest dataset read whole, bytes, unless the caller says otherwise.
MAX_DATASET_BYTES = 1 << 30
#: Largest expansion a filtered (compressed) dataset may claim: DEFLATE's limit is about
#: 1032:1, so a dataset declaring more than this times its stored bytes is damage.
MAX_EXPANSION = 1100
#: At most this many chunks are checked one by one (more: refused as damage).
MAX_CHUNKS = 1 << 20

SIGNATURE = b"\x89HDF\r\n\x1a\n"
_MISSING = object()


class Refused(ValueError):
    """An HDF5 object that cannot be read safely (the message names it)."""


def attribute(obj, key: str, default=_MISSING, *, max_points: int = 1):
    """Attribute ``key`` of a group, dataset or file, read only when it is bounded.

    Parameters
    ----------
    obj : h5py.Group, h5py.Dataset or h5py.File
        The object holding the attribute.
    key : str
        Attribute name.
    default : object, optional
        Returned when the attribute does not exist (without one: :class:`Refused`).
    max_points : int
        Most values the attribute may declare (1: a scalar or a one-element array).

    Returns
    -------
    object
        What h5py reads (``str``, ``bytes``, a NumPy scalar or array).

    Raises
    ------
    Refused
        Missing (without ``default``), more values or bytes than allowed, or a
        variable-length value in a file whose global heap is damaged.
    """
    if key not in obj.attrs:
        if default is _MISSING:
            raise Refused(f"{_name(obj)}: missing attribute {key}")
        return default
    aid = obj.attrs.get_id(key)
    points = aid.get_space().get_simple_extent_npoints()
    tid = aid.get_type()
    size = points * tid.get_size()
    if points > max_points or size > MAX_ATTRIBUTE_BYTES:
        raise Refused(f"{_name(obj)}: attribute {key} declares {points} values of "
                      f"{tid.get_size()} bytes (at most {max_points} read)")
    if uses_heap(tid):
        check_heaps(obj.file.filename)
    return obj.attrs[key]


def check_dataset(dset, *, kinds: str = "biuf", max_bytes: int = MAX_DATASET_BYTES,
                  max_points: int | None = None, what: str = "") -> None:
    """Refuse a dataset that cannot be read whole within bounds.

    Parameters
    ----------
    dset : h5py.Dataset
        The dataset.
    kinds : str
        NumPy dtype kinds accepted (``"biuf"``: booleans, integers, floats).
    max_bytes : int
        Most bytes the dataset may declare.
    max_points : int, optional
        Most values it may declare.
    what : str
        What the values are, for the message (``"samples"``).

    Raises
    ------
    Refused
        Virtual or external storage, a type not in ``kinds``, more values or bytes than
        allowed, more than the file stores for it (times :data:`MAX_EXPANSION` when
        filtered), storage or a chunk beyond the end of the file, or a variable-length
        type in a file whose global heap is damaged.
    """
    import h5py

    name = dset.name
    file_size = os.path.getsize(dset.file.filename)
    plist = dset.id.get_create_plist()
    layout = plist.get_layout()
    if layout == h5py.h5d.VIRTUAL or plist.get_external_count():
        raise Refused(f"{name} is stored in other files")
    tid = dset.id.get_type()
    try:
        kind = dset.dtype.kind
    except (TypeError, ValueError):  # a type NumPy has no dtype for
        kind = "V"
    if kind not in kinds:
        raise Refused(f"{name} holds {_type_text(dset)} values")
    points = dset.id.get_space().get_simple_extent_npoints()
    declared = points * tid.get_size()
    stored = int(dset.id.get_storage_size())
    filtered = plist.get_nfilters() > 0
    if stored > file_size or declared > stored * (MAX_EXPANSION if filtered else 1):
        raise Refused(f"{name} declares {declared} bytes{what and ' of ' + what} but the "
                      f"file stores {stored} bytes for it")
    if max_points is not None and points > max_points:
        raise Refused(f"{name} declares {points} values (at most {max_points} read)")
    if declared > max_bytes:
        raise Refused(f"{name} declares {declared} bytes (at most {max_bytes} read)")
    if layout == h5py.h5d.CONTIGUOUS and declared:
        offset = dset.id.get_offset()
        if offset is None or offset + stored > file_size:
            raise Refused(f"{name}: its {stored} bytes at offset {offset} lie beyond the "
                          f"end of the file ({file_size} bytes)")
    elif layout == h5py.h5d.CHUNKED and declared:
        _check_chunks(dset, file_size, max_bytes, filtered)
    if uses_heap(tid):
        check_heaps(dset.file.filename)


def dataset(dset, *, kinds: str = "biuf", max_bytes: int = MAX_DATASET_BYTES,
            max_points: int | None = None, what: str = "") -> np.ndarray:
    """The whole dataset as an array, after :func:`check_dataset` (same parameters)."""
    check_dataset(dset, kinds=kinds, max_bytes=max_bytes, max_points=max_points, what=what)
    return np.asarray(dset[()])


def _check_chunks(dset, file_size: int, max_bytes: int, filtered: bool) -> None:
    """Every chunk within the file, none larger than ``max_bytes`` once read, and (filtered)
    none stored larger than it could be (a stored chunk that big is no compressed chunk)."""
    chunk_bytes = int(np.prod(dset.chunks, dtype=np.float64)) * dset.id.get_type().get_size()
    if chunk_bytes > max_bytes:
        raise Refused(f"{dset.name}: chunks of {chunk_bytes} bytes (at most {max_bytes})")
    count = dset.id.get_num_chunks()
    if count > MAX_CHUNKS:
        raise Refused(f"{dset.name} declares {count} chunks (at most {MAX_CHUNKS})")
    bad = []

    def visit(info) -> None:
        if bad:
            return
        if info.byte_offset is None or info.byte_offset + info.size > file_size or \
                filtered and info.size > 2 * chunk_bytes + 4096:
            bad.append(info)

    dset.id.chunk_iter(visit)
    if bad:
        info = bad[0]
        raise Refused(f"{dset.name}: a chunk of {info.size} bytes at offset "
                      f"{info.byte_offset} does not fit the file ({file_size} bytes)")


def uses_heap(tid) -> bool:
    """True when reading values of this HDF5 type reads the global heap (variable-length
    strings and sequences, references), also inside compound and array types."""
    from h5py import h5t

    cls = tid.get_class()
    if cls in (h5t.VLEN, h5t.REFERENCE):
        return True
    if cls == h5t.STRING:
        return bool(tid.is_variable_str())
    if cls == h5t.COMPOUND:
        return any(uses_heap(tid.get_member_type(i)) for i in range(tid.get_nmembers()))
    if cls == h5t.ARRAY:
        return uses_heap(tid.get_super())
    return False


# ------------------------------------------------------------------ the global heap
_HEAPS_OK: dict[tuple, None] = {}


def check_heaps(path: str | Path) -> None:
    """Refuse a file holding a global heap collection that HDF5 would loop or overrun on.

    A collection (signature ``GCOL``, version 1, its size, then objects: index (2 bytes),
    reference count (2), reserved (4), size (a length), data padded to 8 bytes; the
    last one, index 0, is the free space, its size counting its own header) is parsed
    by ``libhdf5`` object after object, each one ``size`` further on.  An object of
    index 0 and size 0 never advances (an endless loop); an object running past the
    collection's end makes a later read copy beyond it.  Every place of the file that
    could hold a collection HDF5 would load (the signature, version 1, a size within
    the file) is walked here first: the file is read once, in blocks (checked once per
    file, size and modification time, per process).

    Raises
    ------
    Refused
        Naming the collection's offset and what is wrong with it.
    """
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    if key in _HEAPS_OK:
        return
    with path.open("rb") as fh:
        lengths = _size_of_lengths(fh, st.st_size)
        for offset in _signatures(fh, b"GCOL"):
            _check_collection(fh, offset, st.st_size, lengths)
    _HEAPS_OK[key] = None


def _signatures(fh, signature: bytes, block: int = 1 << 22):
    """Offsets of every occurrence of ``signature`` in the open file (read in blocks)."""
    position, tail = 0, b""
    fh.seek(0)
    while chunk := fh.read(block):
        data = tail + chunk
        start = position - len(tail)
        i = data.find(signature)
        while i >= 0:
            yield start + i
            i = data.find(signature, i + 1)
        tail = data[-(len(signature) - 1):]
        position += len(chunk)


def _size_of_lengths(fh, file_size: int) -> int:
    """The superblock's "size of lengths" (bytes; 8 when no superblock is found)."""
    offset = 0
    while offset + 16 <= file_size:
        fh.seek(offset)
        head = fh.read(16)
        if head[:8] == SIGNATURE:
            version = head[8]
            size = head[14] if version in (0, 1) else head[10]
            return size if size in (2, 4, 8) else 8
        offset = 512 if offset == 0 else 2 * offset
    return 8


def _check_collection(fh, offset: int, file_size: int, lengths: int) -> None:
    fh.seek(offset)
    header = fh.read(8 + lengths)
    if len(header) < 8 + lengths or header[4] != 1:
        return  # HDF5 refuses to load it (wrong version or cut short)
    size = int.from_bytes(header[8:8 + lengths], "little")
    if size < 8 + lengths or offset + size > file_size:
        return  # nothing to walk, or HDF5 cannot read it (beyond the end of the file)
    fh.seek(offset)
    data = fh.read(size)
    p, object_header = 8 + lengths, 8 + lengths
    while p < size:
        if p + object_header > size:  # too small for an object: free space
            return
        index = int.from_bytes(data[p:p + 2], "little")
        length = int.from_bytes(data[p + 8:p + 8 + lengths], "little")
        need = object_header + (-(-length // 8) * 8) if index else length
        if need == 0:
            raise Refused(f"global heap collection at byte {offset}: object at byte "
                          f"{offset + p} has index 0 and size 0 (HDF5 would loop for ever)")
        if p + need > size:
            raise Refused(f"global heap collection at byte {offset}: object {index} at "
                          f"byte {offset + p} declares {length} bytes, beyond the "
                          f"collection's {size}")
        p += need


def _name(obj) -> str:
    return obj.name or "/"


def _type_text(dset) -> str:
    try:
        return str(dset.dtype)
    except (TypeError, ValueError):
        return "unsupported"
