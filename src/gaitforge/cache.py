"""A per-user on-disk cache for expensive, deterministic results (solved gaits, stored starts).

An entry is one file, ``root/<kind>/<key>.bin``: a fixed header (magic bytes, file-format
version, the key, payload length, SHA-256 of the payload) followed by the payload bytes. The
key is the SHA-256 of a canonical JSON document of everything that determines the payload (the
caller's ``parts``) together with :data:`SCHEMA_VERSION`, the gaitforge and CasADi versions,
the Python implementation and the machine type, so that an upgrade of any of them reads as a
miss rather than as a stale entry.

The cache only ever saves time; it never changes a result and never fails a command:

* a missing entry is a miss; a truncated, corrupted, foreign or unreadable entry is a miss too,
  reported by one warning line naming the file, and the file is deleted so that the next
  :meth:`Cache.put` (or :meth:`Cache.get_or_build`) writes a sound one;
* :meth:`Cache.put` writes a temporary file in the entry's own folder and renames it over the
  entry (``os.replace``, atomic on POSIX), so two processes filling the same entry at once
  both succeed and a reader sees either the old file, the new one or none, never a mixture; no
  ``fsync``: a file torn by a power cut fails its checksum and is rebuilt;
* a folder that cannot be written (read-only, full disk, a path through a regular file) gives
  one warning line per :class:`Cache` object, after which that object stops writing and the
  command carries on uncached (entries already there are still read).

Warnings go through :mod:`logging` (logger ``gaitforge.cache``, level WARNING), not
:mod:`warnings`: with no logging configured Python prints exactly the message, one line on
stderr, whereas ``warnings.warn`` adds the file, line and source of the call on a second line.
Silence them with ``logging.getLogger("gaitforge.cache").setLevel(logging.ERROR)``.

Files are created 0600 and folders 0700: a payload may be a serialised solver that the next run
executes, so the cache is private to its user. :meth:`Cache.clear` removes only files named like
entries (or their temporary files), so a cache root pointed at a folder holding other files
leaves those alone.

This module depends on the standard library and :mod:`platformdirs` only.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import logging
import os
import platform
import re
import struct
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path, PurePath
from typing import Any, TypeVar

import platformdirs

from . import __version__

SCHEMA_VERSION = 1
"""Part of every key: raise it when the meaning of a payload changes within one gaitforge version."""

KNOWN_KINDS: tuple[str, ...] = ("gait", "start", "report", "transcription")
"""The kinds gaitforge itself writes (``gaitforge cache info`` lists them even when empty)."""

ENV_VAR = "GAITFORGE_CACHE_DIR"
"""Environment variable that overrides the platform's cache folder."""

_MAGIC = b"GFCACHE\x00"
_FORMAT_VERSION = 1
_HEADER = struct.Struct(">8sH32sQ32s")  # magic, format version, key, payload length, payload SHA-256
_KIND = re.compile(r"[a-z][a-z0-9_-]{0,31}\Z")
_KEY = re.compile(r"[0-9a-f]{64}\Z")
_ENTRY = re.compile(r"[0-9a-f]{64}\.bin\Z")
_TEMPORARY = re.compile(r"\.[0-9a-f]{16}-[A-Za-z0-9_]+\.tmp\Z")

_log = logging.getLogger(__name__)
T = TypeVar("T")


class _DamagedEntry(Exception):
    """An entry file that is not a sound entry for its key (the message says why)."""


@dataclasses.dataclass(frozen=True)
class KindUsage:
    """Entries of one kind: how many, and their size on disk in bytes."""

    entries: int = 0
    size_bytes: int = 0


@dataclasses.dataclass(frozen=True)
class CacheInfo:
    """What a cache holds: its root folder and the entries of each kind (sorted by kind)."""

    root: Path
    enabled: bool
    kinds: Mapping[str, KindUsage]

    @property
    def total(self) -> KindUsage:
        """All kinds together."""
        return KindUsage(sum(k.entries for k in self.kinds.values()),
                         sum(k.size_bytes for k in self.kinds.values()))


def environment_versions() -> dict[str, str]:
    """The versions every key includes: schema, gaitforge, CasADi, Python, machine.

    CasADi's version is read from its installed metadata (:func:`installed_version`), so
    computing a key never imports CasADi; ``"absent"`` when it is not installed. gaitforge's is
    the ``__version__`` of the code actually running (a source checkout may differ from the
    installed distribution). The Python tag and machine type are there because a payload may be
    a pickle or compiled code that only that interpreter and architecture can read.

    >>> sorted(environment_versions())
    ['casadi', 'gaitforge', 'machine', 'python', 'schema']
    """
    return {"schema": str(SCHEMA_VERSION), "gaitforge": __version__, "casadi": installed_version("casadi") or "absent",
            "python": sys.implementation.cache_tag or sys.version, "machine": platform.machine()}


def installed_version(name: str) -> str | None:
    """The installed version of distribution ``name`` (lower-case), None if it is not installed.

    Read from the ``Version:`` header of the ``METADATA`` file of the first ``name-*.dist-info``
    folder on ``sys.path``, where ``importlib.metadata.version`` finds it too; only when there is
    no such folder (an egg, a zip import) from ``importlib.metadata`` itself, which is slow to
    import for one line of a file (docs/walking.md, "Performance").

    >>> installed_version("casadi") == __import__("importlib.metadata").metadata.version("casadi")
    True
    """
    prefix = name.lower() + "-"
    for entry in sys.path:
        folder = Path(entry or ".")
        try:
            infos = sorted(f for f in os.listdir(folder) if f.lower().startswith(prefix) and f.endswith(".dist-info"))
        except OSError:
            continue
        for info in infos:
            version = _metadata_version(folder / info / "METADATA")
            if version is not None:
                return version
    from importlib import metadata  # not at the top: slow to import (see above)

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _metadata_version(path: Path) -> str | None:
    """The ``Version:`` header of a distribution's ``METADATA`` file (None if unreadable)."""
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                if not line.strip():   # the headers end at the first blank line
                    break
                if line.startswith("Version:"):
                    return line.partition(":")[2].strip()
    except (OSError, UnicodeDecodeError):
        return None
    return None


def key_fields(obj: Any, exclude: tuple[str, ...] = ()) -> dict[str, Any]:
    """The fields of dataclass instance ``obj`` that enter a key, by name, but ``exclude``.

    A field marked ``key_omit_default`` in its metadata is left out at its default, so that an
    optional field added later leaves the keys of everything stored without it unchanged.
    """
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)
            if f.name not in exclude
            and not (f.metadata.get("key_omit_default") and getattr(obj, f.name) == f.default)}


def _canonical(obj: Any) -> Any:
    """``json.dumps`` hook: the JSON form of the key parts JSON has no type for."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = key_fields(obj)
        return {"__dataclass__": f"{type(obj).__module__}.{type(obj).__qualname__}", "fields": fields}
    if isinstance(obj, enum.Enum):
        return {"__enum__": f"{type(obj).__module__}.{type(obj).__qualname__}.{obj.name}"}
    if isinstance(obj, (bytes, bytearray, memoryview)):
        return {"__sha256__": hashlib.sha256(obj).hexdigest()}
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=_dumps)
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):  # NumPy arrays and scalars, without NumPy
        return {"__array__": str(obj.dtype), "shape": list(getattr(obj, "shape", ())), "data": obj.tolist()}
    if isinstance(obj, PurePath):
        raise TypeError(f"cache key part {obj}: a path names a file whose content may change; pass its bytes")
    raise TypeError(f"cache key part of type {type(obj).__name__} has no canonical JSON form")


def _dumps(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=_canonical)


def canonical_json(obj: Any) -> str:
    """The canonical JSON text :meth:`Cache.key` hashes (sorted keys, no spaces; dataclasses,
    enums, bytes, sets and NumPy arrays as in the key), for callers that need a digest of the
    same parts without the versions (e.g. a table shipped with the package)."""
    return _dumps(obj)


def _check(kind: str, key: str | None = None) -> None:
    if not isinstance(kind, str) or not _KIND.match(kind):
        raise ValueError(f"cache kind {kind!r}: expected a lower-case name matching {_KIND.pattern}")
    if key is not None and (not isinstance(key, str) or not _KEY.match(key)):
        raise ValueError(f"cache key {key!r}: expected 64 lower-case hexadecimal digits (Cache.key)")


def _pack(key: str, payload: bytes) -> bytes:
    digest = hashlib.sha256(payload).digest()
    return _HEADER.pack(_MAGIC, _FORMAT_VERSION, bytes.fromhex(key), len(payload), digest) + payload


def _unpack(blob: bytes, key: str) -> bytes:
    """The payload of the entry file ``blob`` stored under ``key``; :class:`_DamagedEntry` if unsound."""
    if not blob.startswith(_MAGIC):
        raise _DamagedEntry("truncated (empty or cut inside the header)" if _MAGIC.startswith(blob)
                            else "not a gaitforge cache file")
    if len(blob) < _HEADER.size:
        raise _DamagedEntry(f"truncated ({len(blob)} bytes, the header alone is {_HEADER.size})")
    _, version, stored_key, length, digest = _HEADER.unpack_from(blob)
    if version != _FORMAT_VERSION:
        raise _DamagedEntry(f"file format version {version}, this gaitforge reads {_FORMAT_VERSION}")
    if stored_key != bytes.fromhex(key):
        raise _DamagedEntry("holds the entry of another key")
    payload = blob[_HEADER.size:]
    if len(payload) < length:
        raise _DamagedEntry(f"truncated ({len(payload)} of {length} payload bytes)")
    if len(payload) > length:
        raise _DamagedEntry(f"{len(payload) - length} bytes beyond the recorded payload")
    if hashlib.sha256(payload).digest() != digest:
        raise _DamagedEntry("corrupted (payload checksum mismatch)")
    return payload


def _write_atomic(path: Path, blob: bytes) -> None:
    """Write ``blob`` to a temporary file beside ``path``, then rename it over ``path``."""
    path.parent.parent.mkdir(mode=0o700, parents=True, exist_ok=True)  # the root: 0700 too
    path.parent.mkdir(mode=0o700, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem[:16]}-", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _listing(folder: Path) -> list[Path]:
    """The entries of ``folder``; empty when it is missing or cannot be listed."""
    try:
        return sorted(folder.iterdir())
    except OSError:
        return []


def _kind_folders(root: Path) -> list[Path]:
    return [p for p in _listing(root) if _KIND.match(p.name) and p.is_dir()]


def _one_line(text: object) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= 200 else line[:197] + "..."


@dataclasses.dataclass(frozen=True)
class Cache:
    """A per-user on-disk cache of byte payloads, one folder per kind.

    Parameters
    ----------
    root : pathlib.Path
        Folder of the cache; created on the first write. :meth:`default` gives the user's.
    enabled : bool
        ``False`` (``--no-cache``): :meth:`get` always misses and :meth:`put` writes nothing;
        :meth:`info` and :meth:`clear` still work on ``root``.

    Examples
    --------
    >>> import tempfile
    >>> cache = Cache(Path(tempfile.mkdtemp()))
    >>> key = cache.key("solver", {"model": "five_link", "mesh": [10, 4]})
    >>> cache.get("solver", key) is None
    True
    >>> cache.put("solver", key, b"serialised solver")
    >>> cache.get("solver", key)
    b'serialised solver'
    >>> cache.info().kinds["solver"].entries
    1
    >>> Cache(cache.root, enabled=False).get("solver", key) is None
    True
    >>> cache.clear()
    1
    """

    root: Path
    enabled: bool = True
    # what this object has already warned about ("unwritable", file names): one line each,
    # and after "unwritable" it writes no more
    _warned: set[str] = dataclasses.field(default_factory=set, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @classmethod
    def default(cls, no_cache: bool = False) -> Cache:
        """The user's cache: ``$GAITFORGE_CACHE_DIR`` if set and not empty, else the platform's.

        The platform's folder is ``platformdirs.user_cache_dir("gaitforge")``:
        ``$XDG_CACHE_HOME/gaitforge`` (default ``~/.cache/gaitforge``) on Linux,
        ``~/Library/Caches/gaitforge`` on macOS, ``%LOCALAPPDATA%\\gaitforge\\Cache`` on Windows.

        >>> Cache.default(no_cache=True).enabled
        False
        >>> Cache.default().root.is_absolute()
        True
        """
        override = os.environ.get(ENV_VAR, "").strip()
        if override:
            root = Path(override).expanduser()
        else:
            root = Path(platformdirs.user_cache_dir("gaitforge", appauthor=False))
        return cls(root.absolute(), enabled=not no_cache)

    def key(self, kind: str, parts: Mapping[str, Any]) -> str:
        """The key of the entry of ``kind`` determined by ``parts`` (64 hexadecimal digits).

        ``parts`` holds everything the payload depends on, with string keys: numbers, strings,
        lists, dicts, dataclasses (by type name and fields), enums, bytes (by their SHA-256),
        sets, NumPy arrays (dtype, shape and values). A path is refused (``TypeError``): pass
        the file's bytes, whose change must change the key. The order of a mapping's keys does
        not matter; ``-0.0`` and ``0.0`` differ (a miss, never a wrong hit).

        >>> c = Cache(Path("unused"))
        >>> c.key("gait", {"speed": 12.0, "mesh": (10, 4)}) == c.key("gait", {"mesh": [10, 4], "speed": 12.0})
        True
        >>> c.key("gait", {"speed": 12.0}) == c.key("gait", {"speed": 12.5})
        False
        """
        _check(kind)
        document = {"kind": kind, "parts": parts, "versions": environment_versions()}
        return hashlib.sha256(_dumps(document).encode("ascii")).hexdigest()

    def path(self, kind: str, key: str) -> Path:
        """The file of the entry ``key`` of ``kind`` (whether or not it exists)."""
        _check(kind, key)
        return self.root / kind / f"{key}.bin"

    def get(self, kind: str, key: str) -> bytes | None:
        """The payload stored under ``key``, or ``None`` (a miss, a disabled cache, an unsound file).

        An unsound file (truncated, corrupted, foreign, of another key, unreadable) is
        reported in one warning line naming it and deleted; this never raises for the file's
        sake (a malformed ``kind`` or ``key`` is a programming error: ``ValueError``).
        """
        path = self.path(kind, key)
        if not self.enabled:
            return None
        try:
            blob = path.read_bytes()
        except (FileNotFoundError, NotADirectoryError):
            return None
        except OSError as exc:
            self.discard(path, f"unreadable ({exc.strerror or exc})")
            return None
        try:
            return _unpack(blob, key)
        except _DamagedEntry as exc:
            self.discard(path, str(exc))
            return None

    def put(self, kind: str, key: str, data: bytes) -> None:
        """Store ``data`` under ``key``, atomically; on a write failure warn once and carry on."""
        path = self.path(kind, key)
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f"cache payload must be bytes, got {type(data).__name__}")
        if not self.writable:
            return
        try:
            _write_atomic(path, _pack(key, bytes(data)))
        except OSError as exc:
            self._warned.add("unwritable")
            _log.warning("gaitforge cache: cannot write %s (%s); carrying on without caching",
                         exc.filename or path.parent, _one_line(exc.strerror or exc))

    @property
    def writable(self) -> bool:
        """Whether :meth:`put` still writes: enabled, and no write of this object has failed yet."""
        return self.enabled and "unwritable" not in self._warned

    def discard(self, path: Path, reason: str) -> None:
        """Warn (once per file) that the entry ``path`` is unsound because of ``reason``; delete it."""
        if str(path) not in self._warned:
            self._warned.add(str(path))
            _log.warning("gaitforge cache: ignored %s: %s; it will be rebuilt", path, _one_line(reason))
        with contextlib.suppress(OSError):
            path.unlink()

    def get_or_build(self, kind: str, parts: Mapping[str, Any], build: Callable[[], T],
                     dump: Callable[[T], bytes], load: Callable[[bytes], T]) -> tuple[T, bool]:
        """The value for ``parts``: loaded from the cache (``hit=True``) or built and stored.

        ``load`` raising an ``Exception`` on a payload that passed the checksum (a format the
        loader no longer accepts) counts as a damaged entry: one warning line, then the value
        is built and the entry overwritten. ``dump`` raising: one warning line, the value is
        returned uncached. Interrupts (``KeyboardInterrupt``) propagate from all three.

        Returns
        -------
        value, hit : (T, bool)

        >>> import json, tempfile
        >>> cache = Cache(Path(tempfile.mkdtemp()))
        >>> args = ("gait", {"speed": 12.0}, lambda: {"cost": 1.5}, lambda v: json.dumps(v).encode(), json.loads)
        >>> cache.get_or_build(*args)
        ({'cost': 1.5}, False)
        >>> cache.get_or_build(*args)
        ({'cost': 1.5}, True)
        """
        key = self.key(kind, parts)
        blob = self.get(kind, key)
        if blob is not None:
            try:
                return load(blob), True
            except Exception as exc:
                self.discard(self.path(kind, key), f"its payload does not load ({type(exc).__name__}: {exc})")
        value = build()
        if self.writable:  # a disabled or unwritable cache does not pay for dump()
            try:
                data = dump(value)
            except Exception as exc:
                _log.warning("gaitforge cache: cannot store a %s entry (%s: %s); carrying on without it",
                             kind, type(exc).__name__, _one_line(exc))
                return value, False
            self.put(kind, key, data)
        return value, False

    def info(self) -> CacheInfo:
        """The entries of every kind on disk, and of :data:`KNOWN_KINDS` (zero when absent)."""
        kinds = {kind: KindUsage() for kind in KNOWN_KINDS}
        for folder in _kind_folders(self.root):
            count = size = 0
            for file in _listing(folder):
                if _ENTRY.match(file.name):
                    with contextlib.suppress(OSError):  # removed meanwhile by another process
                        size += file.stat().st_size
                        count += 1
            kinds[folder.name] = KindUsage(count, size)
        return CacheInfo(self.root, self.enabled, dict(sorted(kinds.items())))

    def clear(self, kind: str | None = None) -> int:
        """Delete the entries of ``kind`` (all kinds if ``None``) and their temporary files.

        Returns the number of entries removed. Only files named like entries are touched;
        empty kind folders are removed. A file that cannot be deleted raises ``OSError``
        (an explicit request that could not be carried out).
        """
        if kind is not None:
            _check(kind)
        folders = [self.root / kind] if kind is not None else _kind_folders(self.root)
        removed = 0
        for folder in folders:
            for file in _listing(folder):
                if _ENTRY.match(file.name) or _TEMPORARY.match(file.name):
                    with contextlib.suppress(FileNotFoundError):
                        file.unlink()
                        removed += bool(_ENTRY.match(file.name))
            with contextlib.suppress(OSError):
                folder.rmdir()
        return removed
