"""A saved simulation state as bytes that can only ever be read as numbers.

A state file comes from outside (a master stores it, a user copies it around), so
reading it must not be able to run anything: no pickle, no eval, only ``struct`` and
``numpy.frombuffer`` over a layout fixed here. Layout (little-endian)::

    magic      8 bytes  b"FLXBSTAT"
    version    u32      FORMAT_VERSION
    scene      32 bytes sha256 of the scene file the state belongs to
    sources    32 bytes sha256 of the model package's sources (compiled.source_digest)
    length     u64      bytes of the payload that follows
    payload    one value, encoded as below
    checksum   32 bytes sha256 of everything before it

A value is a one-byte tag and its data: ``N`` None, ``T``/``F`` a bool, ``i`` an int
(i64), ``d`` a float (f64), ``s`` a str (u32 byte count, UTF-8), ``a``/``j`` a float64
/ int64 array (u8 number of dimensions, u64 per dimension, the elements), ``t``/``l``
a tuple / list (u32 count, the items), ``m`` a dict with str keys (u32 count, key and
value pairs). The sizes of the state travel as the arrays' dimensions; the reader
compares them with the simulation it restores into (:func:`check_like`).

Anything else is refused when writing, and a reader refuses, with a message saying
which, a wrong magic number, version or digest, a truncated or overlong file, a
checksum mismatch, a malformed payload and any non-finite float.
"""
from __future__ import annotations

import functools
import hashlib
import math
import struct
from pathlib import Path

import numpy as np

MAGIC = b"FLXBSTAT"
FORMAT_VERSION = 1
_HEADER = struct.Struct("<8sI32s32sQ")
_CHECKSUM_SIZE = 32
_MAX_DEPTH = 16  # nesting of tuples, lists and dicts (the simulation state needs 3)
_MAX_DIMS = 4


class StateFormatError(ValueError):
    """Bytes that are not a valid state for this model; the message says why."""


# -- digests ---------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def source_digest() -> bytes:
    """sha256 of the model package's sources: a state is only valid for the code
    that wrote it (the integrators' hidden state may change between versions)."""
    from ..physics.compiled import source_digest as package_digest
    return bytes.fromhex(package_digest())


def file_digest(path) -> bytes:
    return hashlib.sha256(Path(path).read_bytes()).digest()


# -- writing ---------------------------------------------------------------------
def encode(value, scene_digest: bytes, sources_digest: bytes | None = None) -> bytes:
    """The bytes of ``value`` (None, bools, ints, floats, strs, float64 and int64
    arrays, and tuples, lists and str-keyed dicts of them). TypeError for anything
    else: a state is plain data."""
    parts = []
    _put(value, parts, "state", 0)
    payload = b"".join(parts)
    body = _HEADER.pack(MAGIC, FORMAT_VERSION, _digest32(scene_digest, "scene"),
                        _digest32(source_digest() if sources_digest is None else sources_digest,
                                  "sources"), len(payload)) + payload
    return body + hashlib.sha256(body).digest()


def _digest32(d, what):
    if not (isinstance(d, bytes) and len(d) == 32):
        raise TypeError(f"the {what} digest must be 32 bytes (sha256), got {d!r:.40}")
    return d


def _put(v, out, path, depth):
    if depth > _MAX_DEPTH:
        raise TypeError(f"{path}: nested deeper than {_MAX_DEPTH} levels")
    if v is None:
        out.append(b"N")
    elif isinstance(v, (bool, np.bool_)):
        out.append(b"T" if v else b"F")
    elif isinstance(v, (int, np.integer)):
        if not -2 ** 63 <= int(v) < 2 ** 63:
            raise TypeError(f"{path}: integer {int(v)} does not fit in 64 bits")
        out.append(b"i" + struct.pack("<q", int(v)))
    elif isinstance(v, (float, np.floating)):
        out.append(b"d" + struct.pack("<d", float(v)))
    elif isinstance(v, str):
        data = v.encode("utf-8")
        out.append(b"s" + struct.pack("<I", len(data)) + data)
    elif isinstance(v, np.ndarray):
        if v.dtype == np.float64:
            tag, dtype = b"a", "<f8"
        elif v.dtype == np.int64:
            tag, dtype = b"j", "<i8"
        else:
            raise TypeError(f"{path}: arrays of {v.dtype} are not part of a state "
                            f"(float64 and int64 only)")
        if v.ndim > _MAX_DIMS:
            raise TypeError(f"{path}: an array of {v.ndim} dimensions (at most {_MAX_DIMS})")
        out.append(tag + struct.pack(f"<B{v.ndim}Q", v.ndim, *v.shape) +
                   np.ascontiguousarray(v, dtype=dtype).tobytes())
    elif isinstance(v, (tuple, list)):
        out.append((b"t" if isinstance(v, tuple) else b"l") + struct.pack("<I", len(v)))
        for i, item in enumerate(v):
            _put(item, out, f"{path}[{i}]", depth + 1)
    elif isinstance(v, dict):
        out.append(b"m" + struct.pack("<I", len(v)))
        for key, item in v.items():
            if not isinstance(key, str):
                raise TypeError(f"{path}: dict key {key!r} is not a str")
            _put(key, out, path, depth + 1)
            _put(item, out, f"{path}.{key}", depth + 1)
    else:
        raise TypeError(f"{path}: a {type(v).__name__} is not part of a state (plain "
                        f"numbers, strings, float64/int64 arrays and containers of them)")


# -- reading ---------------------------------------------------------------------
def decode(data, scene_digest: bytes, sources_digest: bytes | None = None):
    """The value ``encode`` wrote, after checking everything the layout promises and
    that it belongs to this scene file and model code; StateFormatError otherwise."""
    scene, sources, value = parse(data)
    check_digests(scene, sources, scene_digest, sources_digest)
    return value


def check_digests(scene, sources, scene_digest, sources_digest=None):
    """StateFormatError unless the digests ``parse`` returned are the expected ones."""
    if scene != scene_digest:
        raise StateFormatError("wrong scene digest: the state was saved from another scene "
                               "file (or another version of it)")
    if sources != (source_digest() if sources_digest is None else sources_digest):
        raise StateFormatError("wrong model digest: the state was saved by another version "
                               "of the model code")


def parse(data):
    """(scene digest, sources digest, value) of state bytes, checking the layout, the
    checksum and that every float is finite; StateFormatError otherwise. Allocates at
    most a copy of ``data``."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise StateFormatError(f"a state must be bytes, not a {type(data).__name__}")
    data = bytes(data)
    if data[:len(MAGIC)] != MAGIC[:len(data)]:
        raise StateFormatError(f"not a flexbeam state: wrong magic number "
                               f"{data[:len(MAGIC)]!r} (expected {MAGIC!r})")
    if len(data) < _HEADER.size:
        raise StateFormatError(f"truncated state: {len(data)} bytes, a state has at least "
                               f"{_HEADER.size + 1 + _CHECKSUM_SIZE}")
    _, version, scene, sources, length = _HEADER.unpack_from(data)
    if version != FORMAT_VERSION:
        raise StateFormatError(f"state format version {version}, this FMU reads version "
                               f"{FORMAT_VERSION}")
    expected = _HEADER.size + length + _CHECKSUM_SIZE
    if len(data) < expected:
        raise StateFormatError(f"truncated state: {len(data)} bytes of {expected}")
    if len(data) > expected:
        raise StateFormatError(f"{len(data) - expected} unexpected bytes after the end of "
                               f"the state ({expected} bytes)")
    body = data[:-_CHECKSUM_SIZE]
    if hashlib.sha256(body).digest() != data[-_CHECKSUM_SIZE:]:
        raise StateFormatError("checksum mismatch: the state was altered or damaged")
    reader = _Reader(memoryview(body)[_HEADER.size:])
    value = reader.value("state", 0)
    if reader.pos != len(reader.buf):
        raise StateFormatError(f"malformed state: {len(reader.buf) - reader.pos} bytes left "
                               f"after the payload")
    return scene, sources, value


class _Reader:
    def __init__(self, buf):
        self.buf = buf
        self.pos = 0

    def take(self, n, path):
        if n > len(self.buf) - self.pos:
            raise StateFormatError(f"malformed state: {path} runs past the end of the payload")
        chunk = self.buf[self.pos:self.pos + n]
        self.pos += n
        return chunk

    def unpack(self, fmt, path):
        s = struct.Struct(fmt)
        return s.unpack(self.take(s.size, path))

    def value(self, path, depth):
        if depth > _MAX_DEPTH:
            raise StateFormatError(f"malformed state: {path} nested deeper than {_MAX_DEPTH}")
        tag = bytes(self.take(1, path))
        if tag == b"N":
            return None
        if tag in (b"T", b"F"):
            return tag == b"T"
        if tag == b"i":
            return self.unpack("<q", path)[0]
        if tag == b"d":
            x = self.unpack("<d", path)[0]
            if not math.isfinite(x):
                raise StateFormatError(f"a non-finite value in the state: {path} = {x}")
            return x
        if tag == b"s":
            (n,) = self.unpack("<I", path)
            try:
                return str(self.take(n, path), "utf-8")
            except UnicodeDecodeError:
                raise StateFormatError(f"malformed state: {path} is not UTF-8 text") from None
        if tag in (b"a", b"j"):
            (ndim,) = self.unpack("<B", path)
            if ndim > _MAX_DIMS:
                raise StateFormatError(f"malformed state: {path} has {ndim} dimensions")
            shape = self.unpack(f"<{ndim}Q", path)
            count = math.prod(shape)
            if count > len(self.buf):  # also bounds the byte count below
                raise StateFormatError(f"malformed state: {path} of shape {shape} runs past "
                                       f"the end of the payload")
            raw = self.take(8 * count, path)
            array = np.frombuffer(raw, dtype="<f8" if tag == b"a" else "<i8")
            array = array.astype(np.float64 if tag == b"a" else np.int64).reshape(shape)
            if tag == b"a" and not np.isfinite(array).all():
                raise StateFormatError(f"a non-finite value in the state: {path} holds "
                                       f"{int(np.count_nonzero(~np.isfinite(array)))} "
                                       f"NaN or infinite entries")
            return array
        if tag in (b"t", b"l"):
            (n,) = self.unpack("<I", path)
            items = [self.value(f"{path}[{i}]", depth + 1) for i in range(self._count(n, path))]
            return tuple(items) if tag == b"t" else items
        if tag == b"m":
            (n,) = self.unpack("<I", path)
            out = {}
            for _ in range(self._count(n, path)):
                key = self.value(path, depth + 1)
                if not isinstance(key, str):
                    raise StateFormatError(f"malformed state: a key of {path} is not a str")
                out[key] = self.value(f"{path}.{key}", depth + 1)
            return out
        raise StateFormatError(f"malformed state: unknown tag {tag!r} at {path}")

    def _count(self, n, path):
        if n > len(self.buf) - self.pos:  # every item takes at least one byte
            raise StateFormatError(f"malformed state: {path} claims {n} items")
        return n


# -- checking against the simulation it is restored into -----------------------------
def check_like(value, template, path="state"):
    """StateFormatError unless ``value`` has the structure of ``template``: the same
    container types and lengths, dict keys, scalar kinds, array dtypes and shapes (the
    sizes of the model), and only finite floats."""
    if isinstance(template, np.ndarray):
        if not (isinstance(value, np.ndarray) and value.dtype == template.dtype):
            raise StateFormatError(f"wrong state: {path} must be a {template.dtype} array, "
                                   f"got {_kind(value)}")
        if value.shape != template.shape:
            raise StateFormatError(f"wrong sizes: {path} has shape {value.shape}, this model "
                                   f"needs {template.shape}")
        if value.dtype == np.float64 and not np.isfinite(value).all():
            raise StateFormatError(f"a non-finite value in the state: {path}")
    elif isinstance(template, (tuple, list)):
        if not (isinstance(value, (tuple, list)) and len(value) == len(template)):
            raise StateFormatError(f"wrong state: {path} must hold {len(template)} items, got "
                                   f"{_kind(value)}")
        for i, (v, t) in enumerate(zip(value, template)):
            check_like(v, t, f"{path}[{i}]")
    elif isinstance(template, dict):
        if not (isinstance(value, dict) and value.keys() == template.keys()):
            raise StateFormatError(f"wrong state: {path} must have the keys "
                                   f"{sorted(template)}, got {_kind(value)}")
        for key in template:
            check_like(value[key], template[key], f"{path}.{key}")
    elif template is None or isinstance(template, (bool, np.bool_)):
        if not (value is None if template is None else isinstance(value, bool)):
            raise StateFormatError(f"wrong state: {path} must be {_kind(template)}, got "
                                   f"{_kind(value)}")
    elif isinstance(template, (int, np.integer)):
        if not (isinstance(value, int) and not isinstance(value, bool)):
            raise StateFormatError(f"wrong state: {path} must be an integer, got {_kind(value)}")
    elif isinstance(template, (float, np.floating)):
        if not (isinstance(value, float) and math.isfinite(value)):
            raise StateFormatError(f"wrong state: {path} must be a finite float, got "
                                   f"{_kind(value)}")
    elif isinstance(template, str):
        if not isinstance(value, str):
            raise StateFormatError(f"wrong state: {path} must be a str, got {_kind(value)}")
    else:
        raise TypeError(f"{path}: a {type(template).__name__} is not part of a state")


def _kind(v):
    if isinstance(v, np.ndarray):
        return f"a {v.dtype} array of shape {v.shape}"
    if isinstance(v, (tuple, list, dict)):
        return f"a {type(v).__name__} of {len(v)} items"
    return f"{type(v).__name__} {v!r:.40}"
