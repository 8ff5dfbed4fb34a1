"""``companion log plot``: PNG figures of a flight (matplotlib, from the ``[plot]`` extra, imported here only).

ground_track.png, altitude.png, airspeed.png, attitude.png (our estimate vs the flight controller's vs truth when
the file has it, with the setpoints against the achieved attitude), and the recorded diagnostics grouped into a few
panels with legends (:func:`diagnostic_panels`): nav_innovations.png (the INS filter's test ratios, innovations
per aiding source, rejections), nav_state.png (its sigmas, biases, wind, baro offset, status) and diagnostics.png
(everything else, e.g. the guidance's internals, per namespace and unit). Time axes are the flight controller's
clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.errors import CompanionError
from companion.logs.layout import DIAGNOSTICS, NAV, SAMPLE_TOPICS, SETPOINT, TRUTH
from companion.logs.mcapio import scan
from companion.logs.output import output_folder
from companion.types import AirData, FcAttitude, FcPosition, GpsFix

TOPICS = {NAV, SETPOINT, TRUTH, DIAGNOSTICS, SAMPLE_TOPICS[GpsFix], SAMPLE_TOPICS[FcPosition],
          SAMPLE_TOPICS[FcAttitude], SAMPLE_TOPICS[AirData]}
EARTH_R_M = 6_371_000.0
MAX_LINES = 6  # per panel of the generic grouping


@dataclass(frozen=True, slots=True)
class Panel:
    """One axes of a diagnostics figure: these keys, one line each (legend), on one y axis."""

    figure: str  # the PNG's name
    title: str
    ylabel: str
    keys: tuple[str, ...]
    transform: str = ""  # "": the value; "sigma": sqrt (a variance shown as a sigma, log axis); "sigma_deg": in deg
    log: bool = False


# The INS filter's diagnostics (companion/nav/ins_ekf.py: diagnostics()), by key prefix, in figure order
NAV_RULES: tuple[tuple[str, str, str, tuple[str, ...], str, bool], ...] = (
    ("nav_innovations.png", "test ratios (rejected above 1)", "ratio", ("nav.tr_",), "", False),
    ("nav_innovations.png", "GPS velocity innovations", "m/s", ("nav.innov_gps_v",), "", False),
    ("nav_innovations.png", "GPS position innovations", "m", ("nav.innov_gps_p",), "", False),
    ("nav_innovations.png", "airspeed (TAS) innovation", "m/s", ("nav.innov_tas",), "", False),
    ("nav_innovations.png", "sideslip innovation", "rad", ("nav.innov_beta",), "", False),
    ("nav_innovations.png", "baro innovation", "m", ("nav.innov_baro",), "", False),
    ("nav_innovations.png", "rejections and resets", "count", ("nav.gps_resets", "nav.gps_rejected",
                                                               "nav.tas_rejected", "nav.baro_rejected"), "", False),
    ("nav_state.png", "attitude sigma", "deg", ("nav.var_att_",), "sigma_deg", True),
    ("nav_state.png", "velocity sigma", "m/s", ("nav.var_v",), "sigma", True),
    ("nav_state.png", "position sigma", "m", ("nav.var_p",), "sigma", True),
    ("nav_state.png", "gyro and accel bias sigmas", "rad/s, m/s^2", ("nav.var_gb", "nav.var_ab"), "sigma", True),
    ("nav_state.png", "wind and baro offset sigmas", "m/s, m", ("nav.var_wind", "nav.var_baro"), "sigma", True),
    ("nav_state.png", "gyro bias", "rad/s", ("nav.gyro_bias_",), "", False),
    ("nav_state.png", "accel bias", "m/s^2", ("nav.accel_bias_",), "", False),
    ("nav_state.png", "wind and baro offset", "m/s, m", ("nav.wind_", "nav.baro_offset"), "", False),
    ("nav_state.png", "status (aiding 0 none 1 air 2 GPS; unhealthy code)", "", ("nav.aiding", "nav.healthy",
                                                                                  "nav.unhealthy_code",
                                                                                  "nav.yaw_aligned"), "", False),
    ("nav_state.png", "dead reckoning", "s", ("nav.dead_reckoning_s",), "", False),
)
UNITS = {"m": "m", "mps": "m/s", "mps2": "m/s^2", "rad": "rad", "radps": "rad/s", "s": "s", "deg": "deg",
         "hz": "Hz", "pa": "Pa"}


def diagnostic_panels(keys: set[str] | list[str]) -> list[Panel]:
    """The recorded diagnostics grouped into panels: the INS filter's by :data:`NAV_RULES`, the rest (the
    guidance's, a tracker's, nav keys no rule knows) per namespace and unit suffix, at most MAX_LINES a panel, in
    diagnostics.png. Every key is in exactly one panel."""
    left = sorted(set(keys))
    panels: list[Panel] = []
    for figure, title, ylabel, prefixes, transform, log in NAV_RULES:
        mine = tuple(k for k in left if k.startswith(prefixes))
        if mine:
            panels.append(Panel(figure, title, ylabel, mine, transform, log))
            left = [k for k in left if k not in mine]
    groups: dict[tuple[str, str], list[str]] = {}
    for k in left:
        space = k.split(".", 1)[0] if "." in k else ""
        unit = UNITS.get(k.rsplit("_", 1)[-1].lower(), "") if "_" in k else ""
        groups.setdefault((space, unit), []).append(k)
    for (space, unit), ks in groups.items():
        for i in range(0, len(ks), MAX_LINES):
            chunk = tuple(ks[i:i + MAX_LINES])
            title = f"{space or 'other'} ({unit or 'no unit'})" + (f" {i // MAX_LINES + 1}" if len(ks) > MAX_LINES
                                                                    else "")
            panels.append(Panel("diagnostics.png", title, unit, chunk))
    return panels


def _series(path: Path | str, progress: Callable[[float], None] | None,
            truth: Path | None) -> dict[str, list[dict[str, Any]]]:
    got: dict[str, list[dict[str, Any]]] = {t: [] for t in TOPICS}
    for r in scan(path, None, progress, frozenset(TOPICS)):
        got[r.topic].append(r.json())
    if truth is not None and not got[TRUTH]:
        got[TRUTH] = [r.json() for r in scan(truth, topics=frozenset((TRUTH,)))]
    return got


def _legend(ax: Any, **kwargs: Any) -> None:
    """A legend where there is something to name (matplotlib warns of an empty one)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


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
    gps, nav, fc, att = (data[SAMPLE_TOPICS[GpsFix]], data[NAV], data[SAMPLE_TOPICS[FcPosition]],
                         data[SAMPLE_TOPICS[FcAttitude]])
    air, sp, truth_rows, diag = data[SAMPLE_TOPICS[AirData]], data[SETPOINT], data[TRUTH], data[DIAGNOSTICS]
    if not any((gps, nav, fc, att, air, sp, truth_rows, diag)):
        raise CompanionError(f"{path}: nothing to plot (no GPS, estimate, FC estimate, air data, setpoints, truth or "
                             "diagnostics records)")
    out = Path(out_dir)
    output_folder(out)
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
    _legend(ax)
    save(fig, "ground_track.png")

    fig, ax = plt.subplots(figsize=(10, 4))
    for label, rows, style in sources:
        if rows:
            ax.plot(t(rows), [r["alt_msl_m"] for r in rows], style, label=label, markersize=2)
    ax.set_xlabel("FC time (s)")
    ax.set_ylabel("altitude AMSL (m)")
    _legend(ax)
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
    _legend(ax)
    save(fig, "airspeed.png")

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for ax, key in zip(axes, ("roll_rad", "pitch_rad", "yaw_rad"), strict=True):
        for label, rows, style in (("ours", nav, "-"), ("FC", att, "--"), ("truth", truth_rows, ":"),
                                   ("setpoint", sp, ".")):
            if rows and not (label == "setpoint" and key == "yaw_rad"):
                ax.plot(t(rows), [math.degrees(r[key]) for r in rows], style, label=label, markersize=2)
        ax.set_ylabel(key.replace("_rad", " (deg)"))
        _legend(ax, loc="upper right")
    axes[-1].set_xlabel("FC time (s)")
    save(fig, "attitude.png")

    if diag:
        panels = diagnostic_panels({k for r in diag for k in r["values"]})
        for figure in dict.fromkeys(p.figure for p in panels):
            mine = [p for p in panels if p.figure == figure]
            fig, axes = plt.subplots(len(mine), 1, figsize=(10, 1.0 + 2.0 * len(mine)), sharex=True,
                                     squeeze=False)
            for ax, panel in zip(axes[:, 0], mine, strict=True):
                for key in panel.keys:
                    rows = [r for r in diag if key in r["values"]]
                    values = [float(r["values"][key]) for r in rows]
                    if panel.transform:
                        values = [math.sqrt(max(v, 0.0)) for v in values]
                        if panel.transform == "sigma_deg":
                            values = [math.degrees(v) for v in values]
                    label = key.split(".", 1)[-1]
                    if panel.transform and label.startswith("var_"):
                        label = "sigma_" + label[4:]
                    ax.plot(t(rows), values, "-", label=label, linewidth=0.8)
                if panel.log:
                    ax.set_yscale("log")
                ax.set_title(panel.title, fontsize=8, loc="left")
                ax.set_ylabel(panel.ylabel, fontsize=7)
                ax.tick_params(labelsize=7)
                _legend(ax, fontsize=6, loc="upper right", ncol=min(len(panel.keys), 4))
            axes[-1, 0].set_xlabel("FC time (s)")
            save(fig, figure)
    return written
