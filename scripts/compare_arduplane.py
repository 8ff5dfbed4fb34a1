#!/usr/bin/env python3
"""Print how close the emulator's ArduPlane profile comes to real ArduPlane (same commands, same measures)."""

from __future__ import annotations

import sys
from pathlib import Path

from sitl.arduplane_check import compare, table

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

if __name__ == "__main__":
    data = Path(sys.argv[1]) if len(sys.argv) > 1 else DATA
    real, emu = compare(data)
    print(table(real, emu))
