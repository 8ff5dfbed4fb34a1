"""The daemon imports only what its configuration needs (issue "benchmarks", item 2): a heavy import pulled in at
start costs the small board tens of MB and tenths of a second (scipy under filterpy alone: 75 MB, 0.6 s).

Each case runs in a fresh interpreter (this test process has imported everything already): the command line's module,
then the service built from the configuration and stepped once, as ``companion run`` does; then ``sys.modules``."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import pytest

from companion.nav.ins_kernels import numba_available

HEAVY = ("scipy", "filterpy", "matplotlib", "jsbsim", "numba", "mavsdk", "mcap", "pymap3d", "sitl")

PROBE = """
import json, sys
import companion.cli
from companion.config import parse_config
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService
svc = CompanionService(parse_config(json.loads(sys.argv[1]), "<test>"), transport=MemoryTransport(), clock=lambda: 0.0)
svc.step(0.0)
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


def top_level_modules(config: dict[str, Any]) -> set[str]:
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(config)], capture_output=True, text=True,
                         timeout=120, check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


def test_default_daemon_imports_none_of_the_heavy_packages() -> None:
    loaded = top_level_modules({"link": {"url": "udpin:127.0.0.1:0"}})
    assert sorted(loaded & set(HEAVY)) == []
    assert {"companion", "numpy", "pymavlink"} <= loaded  # the probe did build the daemon


def test_ins_filter_on_the_plain_path_imports_neither_numba_nor_scipy() -> None:
    # the plain path is the default ([nav] compiled = false): numba would cost ~60 MB resident
    loaded = top_level_modules({"link": {"url": "udpin:127.0.0.1:0"}, "nav": {"estimator": "ins_ekf"}})
    assert sorted(loaded & set(HEAVY)) == []


def test_a_tracker_brings_filterpy_and_only_then() -> None:
    """The probe can see a heavy import: the tracker's filters are filterpy's (and scipy under it)."""
    loaded = top_level_modules({"link": {"url": "udpin:127.0.0.1:0"}, "tracker": {"kind": "ekf"}})
    assert {"filterpy", "scipy"} <= loaded
    assert sorted(loaded & {"matplotlib", "jsbsim", "numba", "mavsdk"}) == []


@pytest.mark.skipif(not numba_available(), reason="numba is not installed (the [fast] extra)")
def test_compiled_ins_filter_brings_numba() -> None:
    loaded = top_level_modules({"link": {"url": "udpin:127.0.0.1:0"},
                                "nav": {"estimator": "ins_ekf", "compiled": True}})
    assert "numba" in loaded
    assert sorted(loaded & {"filterpy", "matplotlib", "jsbsim", "mavsdk"}) == []
