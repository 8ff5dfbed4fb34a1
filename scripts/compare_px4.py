"""Print the emulator's PX4 profile next to real PX4 (../shared/data/px4-sih-offboard.tlog): streams and rates,
GPS time, and the answers to the same recorded companion frames (studies/px4_check.py)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from studies.px4_check import compare, table  # noqa: E402


def main() -> int:
    data = Path(os.environ.get("COMPANION_SHARED_DATA", ROOT.parent / "shared" / "data"))
    real, emu = compare(data)
    print(table(real, emu))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
