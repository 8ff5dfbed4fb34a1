"""``report.png``: one page per run of ``sitl run --out DIR``, drawn from the files the run left there.

Truth comes from ``truth.mcap`` (every loop; ``truth.csv`` at 10 Hz, without the wind, when the run wrote no MCAP);
the companion's estimate (``/nav/estimate``) and setpoints (``/guidance/setpoint``) from the daemon's MCAP logs in the
folder. Panels (their titles are also written into the PNG's ``Description`` text, one per line, so a reader or a test
can tell what the page shows without looking): ground track (with the mission's legs), altitude against its target,
airspeed, roll and pitch against the companion's setpoints, wind (truth and the companion's estimate when it makes
one), and the companion's position, velocity and attitude errors against truth, interpolated onto its own times.

matplotlib (the ``plot`` extra) is imported only here, only when a report is made.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from companion.errors import CompanionError
from companion.geo import LocalFrame
from companion.logs.layout import NAV, SETPOINT, TRUTH
from companion.logs.mcapio import scan
from sitl.run.metrics import daemon_logs
from sitl.scenario import Scenario, mission_items

REPORT_NAME = "report.png"
MAX_POINTS = 4000  # per series: a two-hour flight is 360,000 loops
RELATIVE_FRAMES = frozenset({3, 6})  # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
PANELS = ("ground track", "altitude vs target", "airspeed", "roll vs setpoint", "pitch vs setpoint", "wind",
          "companion position error vs truth", "companion velocity error vs truth",
          "companion attitude error vs truth")


class ReportError(CompanionError):
    """The report could not be drawn (matplotlib missing, nothing recorded)."""


Series = dict[str, np.ndarray]


def _records(path: Path, topic: str) -> list[dict[str, Any]]:
    return [json.loads(r.data) for r in scan(path, topics=frozenset((topic,)))]


def _truth(out_dir: Path, frame: LocalFrame) -> Series:
    mcap = out_dir / "truth.mcap"
    if mcap.exists():
        rows = _records(mcap, TRUTH)
        ned = np.array([frame.to_ned(r["lat_deg"], r["lon_deg"], r["alt_msl_m"]) for r in rows]).reshape(-1, 3)
        nan3 = [math.nan] * 3

        def col(key: str) -> np.ndarray:
            return np.array([math.nan if r.get(key) is None else r[key] for r in rows], dtype=float)

        wind = np.array([r.get("wind_ned_mps") or nan3 for r in rows], dtype=float).reshape(-1, 3)
        return {"t": col("time_us") * 1e-6, "n": ned[:, 0], "e": ned[:, 1], "alt": col("alt_msl_m"),
                "vel": np.array([r["vel_ned_mps"] for r in rows], dtype=float).reshape(-1, 3),
                "tas": col("airspeed_tas_mps"), "roll": col("roll_rad"), "pitch": col("pitch_rad"),
                "yaw": col("yaw_rad"), "wind_n": wind[:, 0], "wind_e": wind[:, 1]}
    with open(out_dir / "truth.csv", encoding="utf-8", newline="") as f:
        rows_csv = list(csv.DictReader(f))

    def c(key: str, scale: float = 1.0) -> np.ndarray:
        return np.array([float(r[key]) * scale for r in rows_csv], dtype=float)

    nan = np.full(len(rows_csv), math.nan)
    d2r = math.pi / 180.0
    return {"t": c("time_s"), "n": c("north_m"), "e": c("east_m"), "alt": c("alt_m"),
            "vel": np.full((len(rows_csv), 3), math.nan), "tas": c("airspeed_mps"), "roll": c("roll_deg", d2r),
            "pitch": c("pitch_deg", d2r), "yaw": c("yaw_deg", d2r), "wind_n": nan, "wind_e": nan}


def _daemon(out_dir: Path, frame: LocalFrame, earlier: frozenset[str]) -> tuple[Series | None, Series | None]:
    logs = daemon_logs(out_dir, earlier)
    nav = [r for p in logs for r in _records(p, NAV)]
    sp = [r for p in logs for r in _records(p, SETPOINT)]
    est: Series | None = None
    if nav:
        ned = np.array([frame.to_ned(r["lat_deg"], r["lon_deg"], r["alt_msl_m"]) for r in nav]).reshape(-1, 3)
        wind = np.array([r.get("wind_ne_mps") or (math.nan, math.nan) for r in nav], dtype=float).reshape(-1, 2)

        def col(key: str) -> np.ndarray:
            return np.array([math.nan if r.get(key) is None else r[key] for r in nav], dtype=float)

        est = {"t": col("time_us") * 1e-6, "n": ned[:, 0], "e": ned[:, 1], "alt": col("alt_msl_m"),
               "vel": np.array([r["vel_ned_mps"] for r in nav], dtype=float).reshape(-1, 3),
               "cas": col("airspeed_cas_mps"), "roll": col("roll_rad"), "pitch": col("pitch_rad"),
               "yaw": col("yaw_rad"), "wind_n": wind[:, 0], "wind_e": wind[:, 1]}
    setpoints: Series | None = None
    if sp:
        setpoints = {k: np.array([r[key] for r in sp], dtype=float)
                     for k, key in (("t", "time_us"), ("roll", "roll_rad"), ("pitch", "pitch_rad"))}
        setpoints["t"] = setpoints["t"] * 1e-6
    return est, setpoints


def _every(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / MAX_POINTS)))


def _wrap(a: np.ndarray) -> np.ndarray:
    wrapped: np.ndarray = (a + math.pi) % (2 * math.pi) - math.pi
    return wrapped


def _interp_angle(t: np.ndarray, tt: np.ndarray, a: np.ndarray) -> np.ndarray:
    return _wrap(np.interp(t, tt, np.unwrap(a)))


def write_report(out_dir: Path, sc: Scenario, frame: LocalFrame, name: str = REPORT_NAME,
                 earlier: frozenset[str] = frozenset()) -> Path:
    """Draw the run in ``out_dir`` into ``out_dir / name``; the file's path. ``earlier``: the daemon logs of an
    earlier run in the folder (:attr:`Runner.earlier_logs`), not drawn."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ReportError("the PNG report needs matplotlib: pip install 'companion-nav[plot]' "
                          "(or sitl run --no-report)") from exc
    if not (out_dir / "truth.mcap").exists() and not (out_dir / "truth.csv").exists():
        raise ReportError(f"{out_dir}: no truth.mcap or truth.csv to draw a report from")
    tr = _truth(out_dir, frame)
    est, sp = _daemon(out_dir, frame, earlier)
    fig = Figure(figsize=(16, 13), dpi=90)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 3).ravel()
    for ax, title in zip(axes, PANELS, strict=True):
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    ts = _every(len(tr["t"]))
    es = _every(len(est["t"])) if est is not None else slice(None)
    t = tr["t"][ts]

    ax = axes[0]  # ground track
    ax.plot(tr["e"][ts], tr["n"][ts], "k-", lw=1.2, label="truth")
    if est is not None:
        ax.plot(est["e"][es], est["n"][es], "b--", lw=0.8, label="companion")
    items = [i for i in mission_items(sc.mission, sc.path) if i.x or i.y]
    # AMSL altitudes of the legs: relative frames are taken above the start point (the home a GCS would set)
    leg_alts = [i.z + (sc.start.alt_m if i.frame in RELATIVE_FRAMES else 0.0) for i in items]
    if items:
        wp = np.array([frame.to_ned(i.lat_deg, i.lon_deg, i.z)[:2] for i in items])
        ax.plot(wp[:, 1], wp[:, 0], "o:", color="tab:orange", label="mission legs")
        for k, (n, e) in enumerate(wp, start=1):
            ax.annotate(str(k), (e, n), textcoords="offset points", xytext=(4, 4))
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)

    ax = axes[1]  # altitude
    ax.plot(t, tr["alt"][ts], "k-", lw=1.2, label="truth")
    if est is not None:
        ax.plot(est["t"][es], est["alt"][es], "b--", lw=0.8, label="companion")
    if items:
        for alt in sorted(set(leg_alts)):
            ax.axhline(alt, color="tab:orange", ls=":", lw=0.8)
        ax.plot([], [], color="tab:orange", ls=":", label="mission altitudes")
    else:
        ax.axhline(sc.hold_alt_m, color="tab:red", ls=":", label="target")
    ax.set_ylabel("altitude AMSL (m)")

    ax = axes[2]  # airspeed
    ax.plot(t, tr["tas"][ts], "k-", lw=1.2, label="truth TAS")
    if est is not None and np.isfinite(est["cas"]).any():
        ax.plot(est["t"][es], est["cas"][es], "b--", lw=0.8, label="companion CAS")
    ax.axhline(sc.hold_airspeed_mps, color="tab:red", ls=":", label="target")
    ax.set_ylabel("airspeed (m/s)")

    for ax, key in ((axes[3], "roll"), (axes[4], "pitch")):  # attitude vs setpoint
        ax.plot(t, np.degrees(tr[key][ts]), "k-", lw=1.2, label="truth")
        if sp is not None:
            ss = _every(len(sp["t"]))
            ax.plot(sp["t"][ss], np.degrees(sp[key][ss]), "r-", lw=0.6, alpha=0.8, label="companion setpoint")
        ax.set_ylabel(f"{key} (deg)")

    ax = axes[5]  # wind
    if np.isfinite(tr["wind_n"]).any():
        ax.plot(t, tr["wind_n"][ts], "k-", lw=1.0, label="truth north")
        ax.plot(t, tr["wind_e"][ts], color="0.5", lw=1.0, label="truth east")
    else:
        ax.text(0.5, 0.5, "no truth wind (truth.csv only)", ha="center", transform=ax.transAxes)
    if est is not None and np.isfinite(est["wind_n"]).any():
        ax.plot(est["t"][es], est["wind_n"][es], "b--", lw=0.8, label="companion north")
        ax.plot(est["t"][es], est["wind_e"][es], "c--", lw=0.8, label="companion east")
    ax.set_ylabel("wind (m/s, towards)")

    err_axes = axes[6:]
    if est is not None and len(tr["t"]) > 1:
        te = est["t"]
        inside = (te >= tr["t"][0]) & (te <= tr["t"][-1])
        te = te[inside]
        n_t, e_t = np.interp(te, tr["t"], tr["n"]), np.interp(te, tr["t"], tr["e"])
        ax = err_axes[0]
        ax.plot(te, np.hypot(est["n"][inside] - n_t, est["e"][inside] - e_t), "b-", lw=0.8, label="horizontal")
        ax.plot(te, est["alt"][inside] - np.interp(te, tr["t"], tr["alt"]), "g-", lw=0.8, label="altitude")
        ax.set_ylabel("error (m)")
        ax = err_axes[1]
        if np.isfinite(tr["vel"]).all():
            dv = est["vel"][inside] - np.stack([np.interp(te, tr["t"], tr["vel"][:, i]) for i in range(3)], axis=1)
            for i, label in enumerate(("north", "east", "down")):
                ax.plot(te, dv[:, i], lw=0.8, label=label)
        ax.set_ylabel("error (m/s)")
        ax = err_axes[2]
        for key in ("roll", "pitch", "yaw"):
            err = _wrap(est[key][inside] - _interp_angle(te, tr["t"], tr[key]))
            ax.plot(te, np.degrees(err), lw=0.8, label=key)
        ax.set_ylabel("error (deg)")
    else:
        for ax in err_axes:
            ax.text(0.5, 0.5, "no companion estimate recorded", ha="center", transform=ax.transAxes)
    for ax in axes[1:]:
        ax.set_xlabel("time (s)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    verdict = "see metrics.json"
    metrics = out_dir / "metrics.json"
    if metrics.exists():
        m = json.loads(metrics.read_text(encoding="utf-8"))
        verdict = "PASS" if m.get("pass") else "FAIL"
    fig.suptitle(f"{sc.scenario.name} (seed {sc.scenario.seed}, {sc.aircraft.model}): {verdict}")
    fig.tight_layout()
    path = out_dir / name
    fig.savefig(path, metadata={"Title": f"sitl run {sc.scenario.name}", "Description": "\n".join(PANELS)})
    return path
