"""Shared fixtures: the real data in ../shared/data, skipped with a reason when absent."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of third-party test data (see its SOURCES.md); skip when it is absent."""
    if not (SHARED_DATA / "SOURCES.md").is_file():
        pytest.skip(f"shared test data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def sample_head() -> Path:
    """The bundled sample head; skip when it is not built."""
    path = REPO / "sample_stages" / "head" / "head.usdc"
    if not path.is_file():
        pytest.skip("the sample head is not built yet (diviseme head --from-ict "
                    "../shared/data/heads/ict-facekit -o sample_stages/head/head.usdc)")
    return path


@pytest.fixture(scope="session", autouse=True)
def own_cache_folder(tmp_path_factory):
    """The LLVM probe's verdicts go to a cache folder of the test run, not the user's."""
    import os

    before = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if before is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = before
