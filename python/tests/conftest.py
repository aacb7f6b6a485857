import os
import tempfile

import pytest

# One feature cache for the whole session, outside the user's (rooms are encoded once).
CACHE = os.environ.get("NAVMEM_TEST_CACHE") or tempfile.mkdtemp(prefix="navmem-pytest-cache-")


@pytest.fixture(scope="session")
def cache_dir() -> str:
    return CACHE
