"""``sitl run``'s report.png: drawn from a short in-process flight's files, a real PNG with the expected panels."""

from __future__ import annotations

import dataclasses
import struct
import sys
import zlib
from pathlib import Path

import pytest

from sitl.run import Runner
from sitl.run.report import PANELS, ReportError, write_report
from sitl.scenario import load_scenario

REPO = Path(__file__).resolve().parents[3]


def png_chunks(path: Path) -> list[tuple[bytes, bytes]]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, i = [], 8
    while i < len(data):
        (n,) = struct.unpack(">I", data[i:i + 4])
        kind, body = data[i + 4:i + 8], data[i + 8:i + 8 + n]
        (crc,) = struct.unpack(">I", data[i + 8 + n:i + 12 + n])
        assert zlib.crc32(kind + body) == crc, kind
        chunks.append((kind, body))
        i += 12 + n
    return chunks


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Runner]:
    sc = load_scenario(REPO / "sitl" / "scenarios" / "crosswind.toml")
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=12.0, settle_s=4.0))
    out = tmp_path_factory.mktemp("run")
    runner = Runner(sc, out, in_process=True)
    runner.run()
    return out, runner


def test_report_is_a_png_with_every_panel(flown: tuple[Path, Runner]) -> None:
    out, runner = flown
    path = write_report(out, runner.sc, runner.sim.frame)
    assert path == out / "report.png"
    chunks = png_chunks(path)
    kinds = [k for k, _ in chunks]
    assert kinds[0] == b"IHDR" and kinds[-1] == b"IEND" and b"IDAT" in kinds
    width, height = struct.unpack(">II", chunks[0][1][:8])
    assert (width, height) == (1440, 1170)  # 16 x 13 in at 90 dpi
    text = dict(body.split(b"\0", 1) for k, body in chunks if k == b"tEXt")
    assert text[b"Description"].decode().split("\n") == list(PANELS)
    assert len(PANELS) == 9
    assert path.stat().st_size > 50_000  # nine panels of lines, not a blank page


def test_report_from_truth_csv_alone(flown: tuple[Path, Runner], tmp_path: Path) -> None:
    out, runner = flown
    (tmp_path / "truth.csv").write_bytes((out / "truth.csv").read_bytes())
    path = write_report(tmp_path, runner.sc, runner.sim.frame)
    assert png_chunks(path)[0][0] == b"IHDR"


def test_missing_matplotlib_is_one_clear_error(flown: tuple[Path, Runner], monkeypatch: pytest.MonkeyPatch) -> None:
    out, runner = flown
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ReportError, match=r"needs matplotlib: pip install 'companion-nav\[plot\]'"):
        write_report(out, runner.sc, runner.sim.frame, name="never.png")
    assert not (out / "never.png").exists()


def test_nothing_to_draw_is_an_error(flown: tuple[Path, Runner], tmp_path: Path) -> None:
    _, runner = flown
    with pytest.raises(ReportError, match=r"no truth\.mcap or truth\.csv"):
        write_report(tmp_path, runner.sc, runner.sim.frame)


def test_report_with_a_mission_draws_its_legs(tmp_path: Path) -> None:
    sc = load_scenario(REPO / "sitl" / "scenarios" / "heading-hold.toml")
    lat, lon = sc.start.lat_deg, sc.start.lon_deg
    text = (REPO / "sitl" / "scenarios" / "heading-hold.toml").read_text(encoding="utf-8")
    text = text.replace('mode = "CRUISE"', 'mode = "AUTO"') + (
        f"\n[mission]\nwaypoints = [[{lat + 0.002}, {lon}, 700.0], [{lat + 0.002}, {lon + 0.003}, 700.0]]\n")
    path = tmp_path / "mission.toml"
    path.write_text(text, encoding="utf-8")
    sc = load_scenario(path)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=6.0, settle_s=2.0))
    assert sc.start.mode == "AUTO" and len(sc.mission.waypoints) == 2
    out = tmp_path / "run"
    runner = Runner(sc, out, direct=True)
    runner.run()
    report = write_report(out, sc, runner.sim.frame)
    assert png_chunks(report)[0][0] == b"IHDR"
