import os

import pytest


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory) -> str:
    """One feature cache for the whole session, outside the user's (rooms are encoded
    once): `NAVMEM_TEST_CACHE`, else a folder under pytest's temporary root (pytest keeps
    the last three runs' and removes older ones)."""
    given = os.environ.get("NAVMEM_TEST_CACHE")
    return given or str(tmp_path_factory.mktemp("feature-cache"))
