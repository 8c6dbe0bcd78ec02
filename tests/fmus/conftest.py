"""FMU fixtures; ``built_fmus`` (every FMU built once per session) is in tests/conftest.py."""

from __future__ import annotations

import pytest

from tests.fmus.fmu_helpers import Extracted


@pytest.fixture(scope="session")
def human_fmu(built_fmus) -> Extracted:
    ex = Extracted(built_fmus["Human"])
    yield ex
    ex.cleanup()
