from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# Test data nobody here wrote lives beside the repository (../shared/data), never inside it.
SHARED_DATA = Path(os.environ.get("COMPANION_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.fail(f"test data missing: {SHARED_DATA} (shared/ must sit beside the repository, or set "
                    "COMPANION_SHARED_DATA)")
    return SHARED_DATA
