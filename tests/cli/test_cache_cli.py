"""``gaitforge cache info|clear`` and the ``--no-cache`` flag every command takes.

The subprocess runs set ``GAITFORGE_CACHE_DIR`` to a scratch folder: no test reads or writes
the real user cache.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from harness import SRC
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitforge.cache import KNOWN_KINDS, Cache
from gaitforge.cli import build_parser, main


def gaitforge(*argv: str, cache_dir) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC), "GAITFORGE_CACHE_DIR": str(cache_dir)}
    return subprocess.run([sys.executable, "-m", "gaitforge", *argv], env=env, capture_output=True, text=True,
                          timeout=120)


def fill(cache: Cache) -> dict[str, int]:
    """Two start entries and one gait entry; the bytes of each kind on disk."""
    for i, n in enumerate([100, 5000]):
        cache.put("start", cache.key("start", {"i": i}), b"s" * n)
    cache.put("gait", cache.key("gait", {"speed": 12.0}), b"g" * 42)
    return {kind: sum(p.stat().st_size for p in (cache.root / kind).glob("*.bin")) for kind in ("start", "gait")}


def test_info_json_and_clear_in_a_subprocess(tmp_path):
    cache = Cache(tmp_path / "c")
    size = fill(cache)
    run = gaitforge("cache", "info", "--json", cache_dir=cache.root)
    assert run.returncode == 0, run.stderr
    info = json.loads(run.stdout)
    assert info["root"] == str(cache.root) and info["enabled"] is True
    assert info["kinds"] == {"start": {"entries": 2, "bytes": size["start"]},
                             "gait": {"entries": 1, "bytes": size["gait"]}, "report": {"entries": 0, "bytes": 0},
                             "transcription": {"entries": 0, "bytes": 0}}
    assert info["total"] == {"entries": 3, "bytes": size["start"] + size["gait"]}

    text = gaitforge("cache", "info", cache_dir=cache.root)
    assert text.returncode == 0 and str(cache.root) in text.stdout
    rows = [line.split()[:2] for line in text.stdout.splitlines()[2:]]
    assert rows == [["gait", "1"], ["report", "0"], ["start", "2"], ["transcription", "0"], ["total", "3"]]

    run = gaitforge("cache", "clear", "--kind", "start", cache_dir=cache.root)
    assert run.returncode == 0 and run.stdout == f"removed 2 start entries from {cache.root}\n"
    assert cache.info().kinds["start"].entries == 0 and cache.info().kinds["gait"].entries == 1
    run = gaitforge("cache", "clear", "--json", cache_dir=cache.root)
    assert run.returncode == 0 and json.loads(run.stdout) == {"root": str(cache.root), "kind": None, "removed": 1}
    assert cache.info().total.entries == 0


def test_info_with_no_cache_still_reports(tmp_path):
    cache = Cache(tmp_path / "c")
    fill(cache)
    run = gaitforge("--no-cache", "cache", "info", "--json", cache_dir=cache.root)
    assert run.returncode == 0 and json.loads(run.stdout)["enabled"] is False
    assert json.loads(run.stdout)["total"]["entries"] == 3


@pytest.mark.parametrize("kind", ["bogus", "../solver", "SOLVER", ""])
def test_bad_kind_exits_2_with_one_line(tmp_path, kind):
    cache = Cache(tmp_path / "c")
    fill(cache)
    run = gaitforge("cache", "clear", "--kind", kind, cache_dir=cache.root)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert f"--kind {kind!r}: not a cache kind (kinds: {', '.join(sorted(KNOWN_KINDS))})" in run.stderr
    assert cache.info().total.entries == 3  # nothing removed


def test_kind_present_only_on_disk_can_be_cleared(tmp_path):
    cache = Cache(tmp_path / "c")
    cache.put("older", cache.key("older", {}), b"x")  # a kind a later or earlier gaitforge wrote
    run = gaitforge("cache", "clear", "--kind", "older", cache_dir=cache.root)
    assert run.returncode == 0 and "removed 1 older entries" in run.stdout


def test_clear_that_cannot_delete_exits_1_with_one_line(tmp_path, monkeypatch, capsys):
    cache = Cache(tmp_path / "c")
    fill(cache)
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", str(cache.root))

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr("pathlib.Path.unlink", refuse)  # as a read-only mount would (root ignores chmod)
    assert main(["cache", "clear"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot clear the cache" in err and "Permission denied" in err


def test_cache_without_action_exits_2(tmp_path):
    run = gaitforge("cache", cache_dir=tmp_path)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "ACTION" in run.stderr


def command_parsers(parser: argparse.ArgumentParser, path=()):
    """Every (command path, parser) below ``parser``, at any depth (``cache info``, ``walk``, ...)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*path, name), sub
                yield from command_parsers(sub, (*path, name))


def test_every_command_accepts_no_cache():
    parsers = dict(command_parsers(build_parser()))
    assert {("walk",), ("sweep",), ("natural",), ("models",), ("cache",), ("cache", "info"),
            ("cache", "clear"), ("reproduce",)} <= set(parsers)
    for path, parser in parsers.items():
        flags = {s for a in parser._actions for s in a.option_strings}
        assert "--no-cache" in flags, path
        assert "--no-cache" in parser.format_help(), path
        assert parser.get_default("no_cache") in (None, argparse.SUPPRESS), path  # never hides the top level's


@pytest.mark.parametrize("argv", [["walk"], ["walk", "--speed", "30"], ["sweep"], ["natural", "four-link"],
                                  ["simulate", "two-link"], ["models"], ["cache", "info"], ["cache", "clear"],
                                  ["passive", "goswami_compass"], ["reproduce"], ["calibrate"]])
def test_no_cache_before_or_after_the_command(argv):
    parser = build_parser()
    assert parser.parse_args(argv).no_cache is False
    assert parser.parse_args([*argv, "--no-cache"]).no_cache is True
    assert parser.parse_args(["--no-cache", *argv]).no_cache is True


def test_a_command_runs_with_no_cache(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("GAITFORGE_CACHE_DIR", str(tmp_path / "c"))
    assert main(["models", "--json", "--no-cache"]) == 0
    assert json.loads(capsys.readouterr().out)
    assert not (tmp_path / "c").exists()


def test_cache_from_args(tmp_path, monkeypatch):
    from gaitforge.cli._common import cache_from_args

    monkeypatch.setenv("GAITFORGE_CACHE_DIR", str(tmp_path))
    assert cache_from_args(build_parser().parse_args(["models"])) == Cache(tmp_path, enabled=True)
    assert cache_from_args(build_parser().parse_args(["models", "--no-cache"])) == Cache(tmp_path, enabled=False)


def test_help_documents_the_cache(tmp_path):
    run = gaitforge("--help", cache_dir=tmp_path)
    assert run.returncode == 0
    assert "GAITFORGE_CACHE_DIR" in run.stdout and "--no-cache" in run.stdout and "gaitforge cache clear" in run.stdout


WORDS = ["info", "clear", "--kind", "start", "gait", "bogus", "../x", "--json", "--no-cache", "", "-h", "--", "x"]


@settings(max_examples=60, deadline=None)
@given(argv=st.lists(st.sampled_from(WORDS), max_size=5))
def test_fuzz_cache_command(argv):
    with tempfile.TemporaryDirectory() as scratch, pytest.MonkeyPatch.context() as patch:
        patch.setenv("GAITFORGE_CACHE_DIR", scratch)
        cache = Cache(Path(scratch))
        cache.put("start", cache.key("start", {}), b"x")
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["cache", *argv])
        assert code in (0, 2), (argv, code, err.getvalue())
        assert "Traceback" not in err.getvalue()
        if code == 2:
            assert err.getvalue().count("\n") == 1, (argv, err.getvalue())
