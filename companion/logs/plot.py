"""``companion log plot``: PNG figures of a flight (matplotlib, from the ``[plot]`` extra, imported here only).

ground_track.png, altitude.png, airspeed.png, attitude.png (our estimate vs the flight controller's vs truth when
the file has it, with the setpoints against the achieved attitude), diagnostics.png (innovations, test ratios and
the guidance's internals, when recorded). Time axes are the flight controller's clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.errors import CompanionError
from companion.logs.layout import DIAGNOSTICS, NAV, SAMPLE_TOPICS, SETPOINT, TRUTH
from companion.logs.mcapio import scan
from companion.types import AirData, FcAttitude, FcPosition, GpsFix

TOPICS = {NAV, SETPOINT, TRUTH, DIAGNOSTICS, SAMPLE_TOPICS[GpsFix], SAMPLE_TOPICS[FcPosition],
          SAMPLE_TOPICS[FcAttitude], SAMPLE_TOPICS[AirData]}
EARTH_R_M = 6_371_000.0


def _series(path: Path | str, progress: Callable[[float], None] | None,
            truth: Path | None) -> dict[str, list[dict[str, Any]]]:
    got: dict[str, list[dict[str, Any]]] = {t: [] for t in TOPICS}
    for r in scan(path, None, progress, frozenset(TOPICS)):
        got[r.topic].append(r.json())
    if truth is not None and not got[TRUTH]:
        got[TRUTH] = [r.json() for r in scan(truth, topics=frozenset((TRUTH,)))]
    return got


def truth_beside(path: Path | str) -> Path | None:
    """The simulator's truth.mcap in the same folder (``sitl run --out DIR`` leaves both there), if any."""
    candidate = Path(path).parent / "truth.mcap"
    return candidate if candidate.is_file() and candidate != Path(path) else None


def plot(path: Path | str, out_dir: Path | str, progress: Callable[[float], None] | None = None,
         truth: Path | None = None) -> list[Path]:
    """The figures of ``path``, with the truth overlaid from the file itself, ``truth``, or a truth.mcap beside."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise CompanionError("log plot needs matplotlib: pip install 'companion-nav[plot]'") from exc
    data = _series(path, progress, truth or truth_beside(path))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gps, nav, fc, att = (data[SAMPLE_TOPICS[GpsFix]], data[NAV], data[SAMPLE_TOPICS[FcPosition]],
                         data[SAMPLE_TOPICS[FcAttitude]])
    air, sp, truth_rows, diag = data[SAMPLE_TOPICS[AirData]], data[SETPOINT], data[TRUTH], data[DIAGNOSTICS]
    ref = next((r for r in (*gps, *fc, *nav, *truth_rows) if r.get("lat_deg") is not None), None)
    written: list[Path] = []

    def t(rows: list[dict[str, Any]]) -> list[float]:
        return [r["time_us"] / 1e6 for r in rows]

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        target = out / name
        fig.savefig(target, dpi=110)
        plt.close(fig)
        written.append(target)

    sources = (("GPS", gps, "."), ("ours", nav, "-"), ("FC", fc, "--"), ("truth", truth_rows, ":"))
    fig, ax = plt.subplots(figsize=(7, 7))
    if ref is not None:
        lat0, lon0 = math.radians(ref["lat_deg"]), math.radians(ref["lon_deg"])
        for label, all_rows, style in sources:
            rows = [r for r in all_rows if r.get("lat_deg") is not None]
            if rows:
                east = [(math.radians(r["lon_deg"]) - lon0) * math.cos(lat0) * EARTH_R_M for r in rows]
                north = [(math.radians(r["lat_deg"]) - lat0) * EARTH_R_M for r in rows]
                ax.plot(east, north, style, label=label, markersize=2)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("ground track")
    ax.axis("equal")
    ax.legend()
    save(fig, "ground_track.png")

    fig, ax = plt.subplots(figsize=(10, 4))
    for label, rows, style in sources:
        if rows:
            ax.plot(t(rows), [r["alt_msl_m"] for r in rows], style, label=label, markersize=2)
    ax.set_xlabel("FC time (s)")
    ax.set_ylabel("altitude AMSL (m)")
    ax.legend()
    save(fig, "altitude.png")

    fig, ax = plt.subplots(figsize=(10, 4))
    if air:
        ax.plot(t(air), [r["cas_mps"] for r in air], ".", label="air data CAS", markersize=2)
    if nav:
        rows = [r for r in nav if r.get("airspeed_cas_mps") is not None]
        ax.plot(t(rows), [float(r["airspeed_cas_mps"]) for r in rows], "-", label="ours CAS")
    if truth_rows:
        rows = [r for r in truth_rows if r.get("airspeed_tas_mps") is not None]
        ax.plot(t(rows), [float(r["airspeed_tas_mps"]) for r in rows], ":", label="truth TAS")
    ax.set_xlabel("FC time (s)")
    ax.set_ylabel("airspeed (m/s)")
    ax.legend()
    save(fig, "airspeed.png")

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for ax, key in zip(axes, ("roll_rad", "pitch_rad", "yaw_rad"), strict=True):
        for label, rows, style in (("ours", nav, "-"), ("FC", att, "--"), ("truth", truth_rows, ":"),
                                   ("setpoint", sp, ".")):
            if rows and not (label == "setpoint" and key == "yaw_rad"):
                ax.plot(t(rows), [math.degrees(r[key]) for r in rows], style, label=label, markersize=2)
        ax.set_ylabel(key.replace("_rad", " (deg)"))
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("FC time (s)")
    save(fig, "attitude.png")

    if diag:
        keys = sorted({k for r in diag for k in r["values"]})
        fig, axes = plt.subplots(len(keys), 1, figsize=(10, 2 + 1.6 * len(keys)), sharex=True, squeeze=False)
        for ax, key in zip(axes[:, 0], keys, strict=True):
            rows = [r for r in diag if key in r["values"]]
            ax.plot(t(rows), [r["values"][key] for r in rows], "-")
            ax.set_ylabel(key, fontsize=7)
        axes[-1, 0].set_xlabel("FC time (s)")
        save(fig, "diagnostics.png")
    return written
