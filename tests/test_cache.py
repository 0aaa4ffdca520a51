"""The per-user cache (gaitforge.cache): round trips, keys, damaged entries, concurrency, failures.

Every test works in its own ``tmp_path`` (or sets ``GAITFORGE_CACHE_DIR`` to one): none reads
or writes the real user cache.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitforge import cache as cache_module
from gaitforge.cache import KNOWN_KINDS, Cache

SRC = Path(__file__).resolve().parents[1] / "src"
PARTS = {"model": "five_link", "mesh": [10, 4], "formulation": "full", "liftoff": True, "speed": 12.0}


@pytest.fixture
def cache(tmp_path):
    return Cache(tmp_path / "cache")


def warnings_of(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "gaitforge.cache" and r.levelno == logging.WARNING]


def codec():
    """dump/load of a dict as JSON: a loader that raises on anything but a JSON object."""
    def load(blob: bytes) -> dict:
        value = json.loads(blob.decode("utf-8"))
        if not isinstance(value, dict):
            raise ValueError("not a JSON object")
        return value

    return (lambda v: json.dumps(v, sort_keys=True).encode()), load


# --- round trip, disabled cache -------------------------------------------------------------

def test_round_trip_and_miss(cache):
    key = cache.key("start", PARTS)
    assert cache.get("start", key) is None
    payload = bytes(range(256)) * 1000
    cache.put("start", key, payload)
    assert cache.get("start", key) == payload
    assert cache.path("start", key) == cache.root / "start" / f"{key}.bin"
    assert cache.get("gait", key) is None  # kinds are separate folders
    cache.put("start", key, b"")  # an empty payload is a valid entry, not a miss
    assert cache.get("start", key) == b""


def test_disabled_cache_neither_reads_nor_writes(cache):
    key = cache.key("gait", PARTS)
    cache.put("gait", key, b"stored")
    off = Cache(cache.root, enabled=False)
    assert off.get("gait", key) is None
    off.put("gait", cache.key("gait", {"other": 1}), b"x")
    assert cache.info().total.entries == 1
    built = []
    value, hit = off.get_or_build("gait", PARTS, lambda: built.append(1) or {"v": 1},
                                  lambda v: pytest.fail("a disabled cache must not dump"), json.loads)
    assert (value, hit, built) == ({"v": 1}, False, [1])


def test_malformed_kind_key_or_payload_is_a_programming_error(cache):
    key = cache.key("gait", PARTS)
    for kind in ["../etc", "Solver", "", "a/b", "x" * 40]:
        with pytest.raises(ValueError, match="cache kind"):
            cache.get(kind, key)
    for bad in ["../../x", key.upper(), key[:-1], key + "0"]:
        with pytest.raises(ValueError, match="cache key"):
            cache.put("gait", bad, b"x")
    with pytest.raises(TypeError, match="bytes"):
        cache.put("gait", key, "text")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="bytes"):
        cache.put("gait", key, 5)  # type: ignore[arg-type]  # bytes(5) would be five zero bytes


# --- keys -------------------------------------------------------------------------------------

def test_key_changes_with_every_part_and_with_the_kind(cache):
    base = cache.key("start", PARTS)
    variants = {"model": "seven_link", "mesh": [10, 5], "formulation": "reduced", "liftoff": False,
                "speed": 12.000000001}
    for name, value in variants.items():
        assert cache.key("start", {**PARTS, name: value}) != base, name
    assert cache.key("start", {**PARTS, "extra": None}) != base
    assert cache.key("start", {k: v for k, v in PARTS.items() if k != "speed"}) != base
    assert cache.key("gait", PARTS) != base
    # the same content in another order or container is the same key
    assert cache.key("start", dict(reversed(list(PARTS.items())))) == base
    assert cache.key("start", {**PARTS, "mesh": (10, 4)}) == base


@pytest.mark.parametrize("which", ["gaitforge", "casadi", "schema", "python", "machine"])
def test_a_version_change_changes_every_key(cache, monkeypatch, which):
    before = cache.key("start", PARTS)
    if which == "gaitforge":
        monkeypatch.setattr(cache_module, "__version__", "99.0.0")
    elif which == "casadi":
        real = cache_module.installed_version
        monkeypatch.setattr(cache_module, "installed_version",
                            lambda name: "9.9.9" if name == "casadi" else real(name))
    elif which == "schema":
        monkeypatch.setattr(cache_module, "SCHEMA_VERSION", cache_module.SCHEMA_VERSION + 1)
    else:  # sys.implementation.cache_tag also names the .pyc files: not patched, only its entry
        versions = cache_module.environment_versions
        monkeypatch.setattr(cache_module, "environment_versions", lambda: {**versions(), which: "other"})
    assert cache.key("start", PARTS) != before


def test_casadi_version_is_read_without_importing_casadi():
    code = ("import sys; from gaitforge.cache import Cache, environment_versions;"
            "Cache('x').key('start', {'a': 1}); print(environment_versions()['casadi'], 'casadi' in sys.modules,"
            "'importlib.metadata' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(SRC)},
                         capture_output=True, text=True, check=True).stdout.split()
    from importlib.metadata import version

    assert out == [version("casadi"), "False", "False"]  # nor importlib.metadata (cache.installed_version)


def test_key_is_the_same_in_a_fresh_interpreter(cache):
    # no id(), hash() or set order may enter a key (string hashing is randomised per process)
    parts = {**PARTS, "names": {"hip", "knee", "ankle", "torso"}}
    code = (f"from gaitforge.cache import Cache; print(Cache('x').key('start', {{**{PARTS!r}, "
            "'names': {'hip', 'knee', 'ankle', 'torso'}}))")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(SRC)},
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == cache.key("start", parts)


@dataclasses.dataclass(frozen=True)
class Mesh:
    intervals: int
    nodes: int


def test_key_parts_beyond_json(cache):
    with_mesh = cache.key("start", {"mesh": Mesh(10, 4)})
    assert with_mesh == cache.key("start", {"mesh": Mesh(10, 4)})
    assert with_mesh != cache.key("start", {"mesh": Mesh(10, 5)})
    assert with_mesh != cache.key("start", {"mesh": {"intervals": 10, "nodes": 4}})  # the type counts
    q = np.linspace(0, 1, 7)
    assert cache.key("gait", {"q": q}) == cache.key("gait", {"q": q.copy()})
    assert cache.key("gait", {"q": q}) != cache.key("gait", {"q": q.astype(np.float32)})
    assert cache.key("gait", {"q": q}) != cache.key("gait", {"q": q.reshape(1, 7)})
    assert cache.key("gait", {"file": b"mass = 1"}) != cache.key("gait", {"file": b"mass = 2"})
    with pytest.raises(TypeError, match="pass its bytes"):
        cache.key("gait", {"model": Path("my_biped.toml")})
    with pytest.raises(TypeError, match="canonical JSON"):
        cache.key("gait", {"f": object()})


# --- damaged entries ----------------------------------------------------------------------------

def _damage(path: Path, how: str, other: Path) -> None:
    blob = path.read_bytes()
    header = cache_module._HEADER.size
    if how == "flipped payload byte":
        i = header + len(blob[header:]) // 2
        path.write_bytes(blob[:i] + bytes([blob[i] ^ 0x01]) + blob[i + 1:])
    elif how == "flipped length":
        path.write_bytes(blob[:header - 33] + bytes([blob[header - 33] ^ 0x01]) + blob[header - 32:])
    elif how.startswith("truncated"):
        path.write_bytes(blob[: {"truncated empty": 0, "truncated magic": 5, "truncated header": header - 1,
                                 "truncated payload": header + 3}[how]])
    elif how == "trailing bytes":
        path.write_bytes(blob + b"\n")
    elif how == "foreign":
        path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 200)
    elif how == "other format version":
        path.write_bytes(blob[:8] + (99).to_bytes(2, "big") + blob[10:])
    elif how == "other key's file":
        path.write_bytes(other.read_bytes())
    elif how == "a folder":
        path.unlink()
        path.mkdir()
        (path / "inside").write_text("x")


DAMAGES = ["flipped payload byte", "flipped length", "truncated empty", "truncated magic", "truncated header",
           "truncated payload", "trailing bytes", "foreign", "other format version", "other key's file", "a folder"]


@pytest.mark.parametrize("how", DAMAGES)
def test_damaged_entry_warns_once_and_is_rebuilt_with_the_same_value(cache, caplog, how):
    dump, load = codec()
    calls = []

    def build():
        calls.append(1)
        return {"cost": 507.89, "q": [0.1, 0.2, 0.3] * 50}

    value, hit = cache.get_or_build("gait", PARTS, build, dump, load)
    other = {**PARTS, "speed": 13.0}
    cache.get_or_build("gait", other, build, dump, load)
    path = cache.path("gait", cache.key("gait", PARTS))
    _damage(path, how, cache.path("gait", cache.key("gait", other)))

    caplog.set_level(logging.WARNING, logger="gaitforge.cache")
    later = Cache(cache.root)  # a later run finds the damaged file
    assert later.get_or_build("gait", PARTS, build, dump, load) == (value, False)
    assert len(calls) == 3
    lines = warnings_of(caplog)
    assert str(path) in lines[0] and "rebuilt" in lines[0] and all("\n" not in line for line in lines)
    if how == "a folder":  # unreadable and not deletable: the run goes on uncached, one more line
        assert len(lines) == 2 and "cannot write" in lines[1]
        return
    assert len(lines) == 1
    assert later.get_or_build("gait", PARTS, build, dump, load) == (value, True)  # overwritten
    assert len(calls) == 3


def test_get_of_a_damaged_entry_is_none_and_deletes_it(cache, caplog):
    key = cache.key("gait", PARTS)
    cache.put("gait", key, b"payload")
    path = cache.path("gait", key)
    path.write_bytes(path.read_bytes()[:-1])
    caplog.set_level(logging.WARNING, logger="gaitforge.cache")
    assert cache.get("gait", key) is None and not path.exists()
    assert cache.get("gait", key) is None  # now a plain miss: no second line
    [line] = warnings_of(caplog)
    assert line == f"gaitforge cache: ignored {path}: truncated (6 of 7 payload bytes); it will be rebuilt"


def test_payload_that_load_rejects_is_rebuilt_and_overwritten(cache, caplog):
    dump, load = codec()
    key = cache.key("gait", PARTS)
    cache.put("gait", key, b"[1, 2, 3]")  # a sound entry whose payload the loader rejects
    caplog.set_level(logging.WARNING, logger="gaitforge.cache")
    assert cache.get_or_build("gait", PARTS, lambda: {"cost": 1.0}, dump, load) == ({"cost": 1.0}, False)
    [line] = warnings_of(caplog)
    assert str(cache.path("gait", key)) in line and "does not load" in line and "not a JSON object" in line
    assert cache.get("gait", key) == dump({"cost": 1.0})
    assert cache.get_or_build("gait", PARTS, lambda: pytest.fail("rebuilt"), dump, load) == ({"cost": 1.0}, True)


def test_dump_failure_warns_and_returns_the_value_uncached(cache, caplog):
    caplog.set_level(logging.WARNING, logger="gaitforge.cache")

    def dump(v):
        raise RuntimeError("cannot serialise\nan external function")

    assert cache.get_or_build("start", PARTS, lambda: 42, dump, int) == (42, False)
    [line] = warnings_of(caplog)
    assert "RuntimeError" in line and "\n" not in line
    assert cache.info().total.entries == 0


def test_interrupt_in_build_or_load_propagates(cache):
    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cache.get_or_build("gait", PARTS, interrupted, bytes, bytes)
    cache.put("gait", cache.key("gait", PARTS), b"x")
    with pytest.raises(KeyboardInterrupt):
        cache.get_or_build("gait", PARTS, lambda: b"y", bytes, lambda b: interrupted())


# --- concurrency ----------------------------------------------------------------------------------

N_PAYLOAD = 4 * 1024 * 1024


def _writer(root: str, key: str, letter: bytes, rounds: int, barrier) -> int:
    cache = Cache(Path(root))
    barrier.wait()
    for _ in range(rounds):
        cache.put("start", key, letter * N_PAYLOAD)
    return int(cache.writable)


def _reader(root: str, key: str, barrier, done) -> dict[str, int]:
    """Read the entry until ``done`` is set: how often it was absent, unsound, vanished, sound."""
    path = Cache(Path(root)).path("start", key)
    barrier.wait()
    seen = {"absent": 0, "unsound": 0, "vanished": 0, "sound": 0}
    while not done.is_set() and sum(seen.values()) < 100_000:
        try:
            blob = cache_module._unpack(path.read_bytes(), key)
            seen["sound" if blob in (b"a" * N_PAYLOAD, b"b" * N_PAYLOAD) else "unsound"] += 1
        except FileNotFoundError:
            seen["vanished" if seen["sound"] else "absent"] += 1
        except cache_module._DamagedEntry:
            seen["unsound"] += 1
    return seen


def test_two_processes_filling_the_same_entry_both_succeed(cache):
    key = cache.key("start", PARTS)
    ctx = multiprocessing.get_context("spawn")
    manager = ctx.Manager()
    barrier, done = manager.Barrier(3), manager.Event()
    with ctx.Pool(3) as pool:
        writers = [pool.apply_async(_writer, (str(cache.root), key, letter, 25, barrier)) for letter in (b"a", b"b")]
        reader = pool.apply_async(_reader, (str(cache.root), key, barrier, done))
        assert [w.get(timeout=120) for w in writers] == [1, 1]  # neither gave up writing
        done.set()
        seen = reader.get(timeout=120)
    manager.shutdown()
    # never a torn or mixed file, and once there the entry never vanishes (os.replace)
    assert seen["unsound"] == 0 and seen["vanished"] == 0, seen
    assert seen["sound"] > 0, seen
    assert cache.get("start", key) in (b"a" * N_PAYLOAD, b"b" * N_PAYLOAD)
    assert sorted(p.name for p in (cache.root / "start").iterdir()) == [f"{key}.bin"]  # no temporary left


# --- unwritable cache -------------------------------------------------------------------------------

def test_cache_under_a_regular_file_warns_once_and_carries_on(tmp_path, caplog):
    # chmod cannot make a folder read-only for root (CI runs as root); a path through a regular
    # file cannot be created by anybody
    (tmp_path / "file").write_text("not a folder")
    cache = Cache(tmp_path / "file" / "cache")
    caplog.set_level(logging.WARNING, logger="gaitforge.cache")
    dump, load = codec()
    for speed in (12.0, 13.0, 14.0):
        assert cache.get_or_build("gait", {"speed": speed}, lambda: {"s": 1}, dump, load) == ({"s": 1}, False)
    [line] = warnings_of(caplog)
    assert "cannot write" in line and str(tmp_path / "file") in line and "without caching" in line
    assert not cache.writable and cache.info().total.entries == 0 and cache.clear() == 0


FULL_DISK = """
import json, logging, resource, signal, sys
from pathlib import Path
from gaitforge.cache import Cache
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))
cache = Cache(Path(sys.argv[1]))
small = cache.get_or_build("gait", {"n": 1}, lambda: b"s" * 100, bytes, bytes)
big = cache.get_or_build("start", {"n": 2}, lambda: b"b" * 200000, bytes, bytes)
again = cache.get_or_build("start", {"n": 3}, lambda: b"c" * 300000, bytes, bytes)
print(json.dumps([small[1], len(big[0]), len(again[0]), cache.writable]))
"""


def test_a_write_that_the_kernel_refuses_warns_once_and_leaves_no_file(tmp_path):
    # no tiny tmpfs can be mounted here; a file-size limit (RLIMIT_FSIZE) makes the kernel refuse
    # the write itself (EFBIG), as a full disk (ENOSPC) would, for root too
    resource = pytest.importorskip("resource")
    assert hasattr(resource, "RLIMIT_FSIZE")
    run = subprocess.run([sys.executable, "-c", FULL_DISK, str(tmp_path / "c")],
                         env={**os.environ, "PYTHONPATH": str(SRC)}, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout) == [False, 200000, 300000, False]
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot write" in lines[0] and "too large" in lines[0].lower(), run.stderr
    files = sorted(p.relative_to(tmp_path / "c").as_posix() for p in (tmp_path / "c").rglob("*") if p.is_file())
    assert len(files) == 1 and files[0].startswith("gait/")  # the small entry, and no temporary file
    assert Cache(tmp_path / "c").get_or_build("gait", {"n": 1}, lambda: b"", bytes, bytes) == (b"s" * 100, True)


def test_a_read_only_cache_still_serves_its_entries(tmp_path, monkeypatch, caplog):
    cache = Cache(tmp_path)
    key = cache.key("gait", PARTS)
    cache.put("gait", key, b"stored")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "gait"))

    monkeypatch.setattr(cache_module.tempfile, "mkstemp", refuse)  # as a read-only mount would
    reader = Cache(tmp_path)
    caplog.set_level(logging.WARNING, logger="gaitforge.cache")
    assert reader.get_or_build("gait", PARTS, lambda: pytest.fail("rebuilt"), bytes, bytes) == (b"stored", True)
    assert reader.get_or_build("gait", {"new": 1}, lambda: b"n", bytes, bytes) == (b"n", False)
    assert len(warnings_of(caplog)) == 1 and "Permission denied" in warnings_of(caplog)[0]


# --- info, clear, default location -------------------------------------------------------------------

def test_info_counts_and_sizes_and_clear(cache):
    sizes = {"start": [10, 2000, 0], "gait": [7]}
    for kind, lengths in sizes.items():
        for i, n in enumerate(lengths):
            cache.put(kind, cache.key(kind, {"i": i}), b"x" * n)
    cache.put("mykind", cache.key("mykind", {}), b"abc")
    (cache.root / "notes.txt").write_text("a user's file")
    (cache.root / "start" / "README").write_text("not an entry")
    (cache.root / "start" / f".{'0' * 16}-abc_12.tmp").write_bytes(b"left by a killed process")

    info = cache.info()
    on_disk = {k: sum(p.stat().st_size for p in (cache.root / k).glob("*.bin")) for k in ["start", "gait", "mykind"]}
    assert info.root == cache.root and set(info.kinds) == {*KNOWN_KINDS, "mykind"}
    assert {k: (u.entries, u.size_bytes) for k, u in info.kinds.items()} == {
        "start": (3, on_disk["start"]), "gait": (1, on_disk["gait"]), "mykind": (1, on_disk["mykind"]),
        "report": (0, 0), "transcription": (0, 0)}
    assert on_disk["start"] == 2010 + 3 * cache_module._HEADER.size
    assert (info.total.entries, info.total.size_bytes) == (5, sum(on_disk.values()))

    assert cache.clear("start") == 3
    assert cache.info().kinds["start"].entries == 0 and (cache.root / "start" / "README").exists()
    assert not list((cache.root / "start").glob(".*.tmp"))
    assert cache.clear("start") == 0
    assert cache.clear() == 2
    assert cache.info().total.entries == 0
    assert (cache.root / "notes.txt").exists()  # only files named like entries are removed
    with pytest.raises(ValueError):
        cache.clear("../x")


def test_info_of_a_missing_root(tmp_path):
    info = Cache(tmp_path / "nowhere").info()
    assert info.total.entries == 0 and set(info.kinds) == set(KNOWN_KINDS)


def test_default_location(monkeypatch, tmp_path):
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", str(tmp_path / "mine"))
    assert Cache.default() == Cache(tmp_path / "mine", enabled=True)
    assert Cache.default(no_cache=True) == Cache(tmp_path / "mine", enabled=False)
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", "~/gf-cache")
    assert Cache.default().root == Path.home() / "gf-cache"
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", "rel")
    assert Cache.default().root == tmp_path / "rel"  # absolute: the same folder after a chdir
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", "")  # empty counts as unset
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert Cache.default().root == tmp_path / "xdg" / "gaitforge"
    import platformdirs

    assert Cache.default().root == Path(platformdirs.user_cache_dir("gaitforge", appauthor=False)).absolute()


def test_entries_are_private_to_the_user(cache):
    key = cache.key("start", PARTS)
    cache.put("start", key, b"code the next run executes")
    assert cache.path("start", key).stat().st_mode & 0o077 == 0
    assert (cache.root / "start").stat().st_mode & 0o077 == 0


def test_cache_pickles_for_worker_processes(cache):
    import pickle

    copy = pickle.loads(pickle.dumps(cache))
    assert copy == cache and copy.writable


def test_docs_state_the_header_size():
    docs = (Path(__file__).resolve().parents[1] / "docs" / "walking.md").read_text(encoding="utf-8")
    assert f" {cache_module._HEADER.size}-byte header:" in docs


def test_the_doctests_use_the_scratch_cache_too(request):
    # the scratch cache is set up by the repository's root conftest.py, which covers the doctests
    # of src/gaitforge as well as tests/ (a conftest under tests/ would not)
    doctests = [item for item in request.session.items if type(item).__name__ == "DoctestItem"]
    if not doctests:
        pytest.skip("no doctest collected in this run (run from the repository root)")
    assert all("scratch_cache" in item.fixturenames for item in doctests)
