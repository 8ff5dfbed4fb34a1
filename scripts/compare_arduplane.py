#!/usr/bin/env python3
"""Print how close the emulator's ArduPlane profile comes to real ArduPlane (same commands, same measures)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # studies/ is not installed: it lives in the checkout

import studies.arduplane_check as check  # noqa: E402

DATA = Path(os.environ.get("COMPANION_SHARED_DATA", ROOT.parent / "shared" / "data"))

if __name__ == "__main__":
    data = Path(sys.argv[1]) if len(sys.argv) > 1 else DATA
    real, emu = check.compare(data)
    print("ArduPlane 4.7 on ArduPilot's SITL `plane` vs the emulator's ArduPlane loop on the 6-DOF "
          "`arduplane-sitl-plane`")
    print(check.table(real, emu))
    if "replay" in check.LAST_ESTIMATE_ERRORS:
        print(f"emulator's FC estimate against the truth over the replay: {check.LAST_ESTIMATE_ERRORS['replay'].row()}")
