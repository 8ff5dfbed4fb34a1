"""`[live] enabled` without the foxglove-sdk package: one error line, and the daemon runs without a live view (this
file does not need the package: it hides it when it is installed)."""

from __future__ import annotations

import dataclasses
import logging
import sys

import pytest

from companion.config import CompanionConfig, LiveConfig
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService


def test_live_enabled_without_foxglove_sdk_says_so_and_runs_on(monkeypatch: pytest.MonkeyPatch,
                                                              caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # `import foxglove` raises ImportError
    cfg = dataclasses.replace(CompanionConfig(), live=LiveConfig(enabled=True, port=0))
    with caplog.at_level(logging.ERROR, logger="companion.live"):
        svc = CompanionService(cfg, MemoryTransport(), clock=lambda: 0.0)
    assert svc.live is None
    assert any("foxglove-sdk" in r.getMessage() for r in caplog.records)
    svc.step(0.0)
    assert svc.summary()["live"] == {}
    svc.sink.close()
