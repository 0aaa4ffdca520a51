"""For every test the suite collects, the tests under ``tests/`` and the doctests under
``src/gaitforge`` alike: no test reads or writes the real per-user cache (gaitforge.cache).

Every test, and every ``gaitforge`` subprocess a test starts (it inherits the environment),
uses one scratch cache folder for the whole session unless the test sets its own; under
pytest-xdist each worker has its own (its own ``tmp_path_factory`` root). The parallel run's
rules are in ``tests/conftest.py``.
"""

import pytest


def pytest_addoption(parser, pluginmanager):
    # The default options ask pytest-xdist for workers (``--numprocesses auto``); without it
    # (not installed, or ``-p no:xdist``) the same options are accepted and the run is serial.
    if not pluginmanager.has_plugin("xdist"):
        group = parser.getgroup("xdist stand-in", "pytest-xdist's options, ignored: pytest-xdist is not loaded")
        group.addoption("--numprocesses", dest="numprocesses", default=None, help="ignored")
        group.addoption("--dist", dest="dist", default="no", help="ignored")



@pytest.fixture(scope="session", autouse=True)
def scratch_cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GAITFORGE_CACHE_DIR", str(tmp_path_factory.mktemp("gaitforge-cache")))
        yield
