"""Suite-wide: the parallel run (pytest-xdist, ``-n auto`` in the default options) keeps the
guarantees of a serial one. (The scratch cache every test and doctest uses is set up by the
``conftest.py`` at the repository's root.)

Two rules make the parallel run behave like the serial one; without pytest-xdist (``-n 0`` or
``-p no:xdist``) both do nothing:

* A test marked ``alone`` (it bounds the wall time of a reaction: a signal's, a refusal's) runs
  while no other test runs, so that the other worker's load cannot push it past its bound. The
  ``alone`` tests share one ``xdist_group`` and so run one after another on one worker, which
  holds the turn from the first to the last of a consecutive run of them.
* Tests that use the same module-scoped fixture run on one worker (an ``xdist_group`` per test
  module), so that the fixture (often a solve of seconds) is computed once, as in a serial run.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

try:
    import fcntl
except ImportError:  # not POSIX: no turn-taking (the serial guarantees need none)
    fcntl = None  # type: ignore[assignment]

ALONE = "alone"


def _shares_a_module_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:  # doctests
        return False
    return any(defs[-1].scope == "module" for defs in info.name2fixturedefs.values() if defs)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker(ALONE) is not None:
            item.add_marker(pytest.mark.xdist_group(ALONE))
        elif _shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


class _Turns:
    """Take turns between the workers of one parallel run: a reader-writer lock on two files in
    the run's common temporary folder. A normal test holds the run lock shared, an ``alone`` test
    exclusively; an ``alone`` test waiting for the run lock holds the gate, which a normal test
    passes before it takes the run lock, so a stream of normal tests cannot starve it."""

    def __init__(self, folder: Path):
        self.gate = open(folder / "gate.lock", "a")  # held for the session
        self.run = open(folder / "run.lock", "a")
        self.alone = False

    @contextlib.contextmanager
    def shared(self):
        fcntl.flock(self.gate, fcntl.LOCK_EX)
        fcntl.flock(self.run, fcntl.LOCK_SH)
        fcntl.flock(self.gate, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(self.run, fcntl.LOCK_UN)

    def take_alone(self):
        if not self.alone:
            fcntl.flock(self.gate, fcntl.LOCK_EX)
            fcntl.flock(self.run, fcntl.LOCK_EX)
            self.alone = True

    def give_back(self):
        if self.alone:
            fcntl.flock(self.run, fcntl.LOCK_UN)
            fcntl.flock(self.gate, fcntl.LOCK_UN)
            self.alone = False


def _turns(config) -> _Turns | None:
    turns = getattr(config, "_gaitforge_turns", None)
    if turns is None and fcntl is not None and hasattr(config, "workerinput") and config.option.basetemp:
        # xdist gives each worker the folder <run's basetemp>/<worker id>
        turns = config._gaitforge_turns = _Turns(Path(config.option.basetemp).parent)
    return turns


def _is_alone(item) -> bool:
    return item is not None and item.get_closest_marker(ALONE) is not None


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    turns = _turns(item.config)
    if turns is None:
        return (yield)
    if not _is_alone(item):
        with turns.shared():
            return (yield)
    turns.take_alone()
    try:
        return (yield)
    finally:
        if not _is_alone(nextitem):
            turns.give_back()
