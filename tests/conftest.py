"""Suite-wide: no test reads or writes the real per-user cache (gaitforge.cache).

Every test, and every ``gaitforge`` subprocess a test starts (it inherits the environment),
uses one scratch cache folder for the whole session unless the test sets its own.
"""

import pytest


@pytest.fixture(scope="session", autouse=True)
def scratch_cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GAITFORGE_CACHE_DIR", str(tmp_path_factory.mktemp("gaitforge-cache")))
        yield
