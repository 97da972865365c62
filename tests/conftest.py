"""Shared fixtures: a real `terresoro router` process, its client configuration, the
reference data. The helpers themselves live in :mod:`support`.

Tests under ``tests/system/`` are marked ``system`` (processes, routers, network hosts);
``make test-fast`` runs the others.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from support import IN_CI, REFERENCE, RouterProcess


def pytest_collection_modifyitems(config, items):
    """Mark every test under tests/system/ as ``system``."""
    system = Path(__file__).resolve().parent / "system"
    for item in items:
        if system in Path(item.fspath).resolve().parents:
            item.add_marker(pytest.mark.system)


@pytest.fixture
def router():
    """A fresh router process on a free loopback port; yields the RouterProcess."""
    r = RouterProcess().start()
    try:
        yield r
    finally:
        r.stop()


@pytest.fixture
def bus_config(router):
    """A client BusConfig connected to the test's router."""
    from common.bus import BusConfig

    return BusConfig(mode="client", connect=[router.endpoint])


@pytest.fixture
def reference() -> Path:
    """The reference measurements folder; skips (fails in CI) when it is absent."""
    if not REFERENCE.is_dir():
        if IN_CI:
            pytest.fail(f"reference data missing at {REFERENCE} (CI must have shared/)")
        pytest.skip(f"reference data not found at {REFERENCE} (set TERRESORO_REFERENCE)")
    return REFERENCE
