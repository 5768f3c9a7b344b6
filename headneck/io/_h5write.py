"""The HDF5 calls of :func:`headneck.io.hdf5.write_trajectory`, made through h5py's low-level API.

The file is the one h5py's high-level API writes, byte for byte (``tests/test_storage.py`` writes both
and compares the bytes): the same HDF5 calls in the same order with the same property lists —
``h5a.create`` + ``write`` with the datatype h5py derives from the value (``h5t.py_create`` of its
dtype: vlen UTF-8 for ``str``, vlen ASCII for ``bytes``, fixed length for ``numpy.bytes_``), a
dataset creation list with time tracking off (h5py's default, HDF5's is on). What it
skips is h5py's Python around each call (an ``AttributeManager`` per object, a dtype guess, two
datatype builds and an existence test per attribute, the keyword handling of ``create_dataset``):
about 35 us of CPU an attribute through h5py, ~15 here, and a file has ~110 of them. Chunked datasets
(compressed, or a fill value) still go through h5py's ``create_dataset`` so that its chunk shape
choice stays the one their layout had. Groups are made as ``h5py.Group.create_group`` makes them.
"""

from __future__ import annotations

import h5py
import numpy as np
from h5py import h5a, h5d, h5g, h5p, h5s, h5t

try:  # h5py's own conversion of a value to the array it writes (private: kept for what _array does not handle)
    from h5py._hl.base import array_for_new_object
except ImportError:  # pragma: no cover - an h5py that moved it: numpy's conversion (lists of str are arrays already)
    def array_for_new_object(value):
        return np.asarray(value, order="C")

__all__ = ["write_attr", "create_dataset", "create_group"]

_TYPES = {}  # (dtype str, string info) -> (file type, memory type), as h5py builds them per attribute
_SPACES = {}  # shape -> simple dataspace (h5a.create and h5d.create copy it)
_CACHE_SIZE = 256  # entries of each, at most (a long sweep must not grow them without bound)


def _array(value):
    """``value`` as the array h5py writes for it (``h5py._hl.base.array_for_new_object``: ``str`` and
    ``bytes`` become vlen strings, numbers and numeric arrays ``numpy.asarray`` in C order; anything
    else, e.g. a list, goes through h5py's own conversion)."""
    kind = type(value)
    if kind is str:
        return np.array(value, dtype=h5py.string_dtype())
    if kind is bytes:
        return np.array(value, dtype=h5py.string_dtype("ascii"))
    if kind in (float, int, bool) or (isinstance(value, (np.ndarray, np.generic)) and value.dtype.kind != "O"):
        return np.asarray(value, order="C")
    return array_for_new_object(value)


def _types(dtype):
    key = (dtype.str, h5t.check_string_dtype(dtype))  # dtype equality ignores the vlen metadata
    types = _TYPES.get(key)
    if types is None:
        if len(_TYPES) >= _CACHE_SIZE:  # e.g. one fixed-length string type per criteria text length
            _TYPES.clear()
        types = _TYPES[key] = (h5t.py_create(dtype, logical=True), h5t.py_create(dtype))
    return types


def _space(shape):
    space = _SPACES.get(shape)
    if space is None:
        if len(_SPACES) >= _CACHE_SIZE:  # a sweep's cases have as many sample counts as lengths
            _SPACES.clear()
        space = _SPACES[shape] = h5s.create_simple(shape)
    return space


def write_attr(obj_id, name, value):
    """Create attribute ``name`` (str, stored UTF-8 encoded as h5py stores it) on a new object ``obj_id``
    (a low-level h5py ObjectID) holding ``value`` (as converted by ``headneck.io.hdf5._attr_value``)."""
    data = _array(value)
    file_type, memory_type = _types(data.dtype)
    attr = h5a.create(obj_id, name.encode("utf-8"), file_type, _space(data.shape))
    try:
        attr.write(data, mtype=memory_type)
    finally:
        attr.close()


def create_dataset(parent_id, name, data, options):
    """A new dataset ``name`` in ``parent_id`` holding ``data``, with ``options`` the keywords of
    ``h5py.Group.create_dataset`` (``headneck.io.hdf5._storage_options``); returns its DatasetID."""
    if options:
        group = h5py.Group(parent_id)
        if "fillvalue" in options:  # every chunk is the fill value: none is written (0 bytes stored)
            return group.create_dataset(name, shape=data.shape, dtype=data.dtype, **options).id
        return group.create_dataset(name, data=data, **options).id
    data = np.asarray(data, order="C")
    dcpl = h5p.create(h5p.DATASET_CREATE)
    dcpl.set_obj_track_times(False)
    dset = h5d.create(parent_id, name.encode("utf-8"), _types(data.dtype)[0], _space(data.shape), dcpl=dcpl)
    dset.write(h5s.ALL, h5s.ALL, data)
    return dset


def create_group(root_id, path):
    """A new group ``path`` ("a" or "a/b": missing intermediate groups are created, by HDF5) under
    ``root_id``, made as ``h5py.Group.create_group`` makes it (link creation list creating intermediate
    groups, with the name's character set; time tracking off); returns its GroupID."""
    try:
        name, cset = path.encode("ascii"), h5t.CSET_ASCII
    except UnicodeEncodeError:
        name, cset = path.encode("utf-8"), h5t.CSET_UTF8
    lcpl = h5p.create(h5p.LINK_CREATE)
    lcpl.set_create_intermediate_group(True)
    lcpl.set_char_encoding(cset)
    gcpl = h5p.create(h5p.GROUP_CREATE)
    if h5py.get_config().track_order:
        gcpl.set_link_creation_order(h5p.CRT_ORDER_TRACKED | h5p.CRT_ORDER_INDEXED)
        gcpl.set_attr_creation_order(h5p.CRT_ORDER_TRACKED | h5p.CRT_ORDER_INDEXED)
    gcpl.set_obj_track_times(False)
    return h5g.create(root_id, name, lcpl=lcpl, gcpl=gcpl)
