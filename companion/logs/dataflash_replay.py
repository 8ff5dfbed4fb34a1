"""``companion log replay`` of an ArduPilot DataFlash log (``.bin`` / ``.log``): its raw sensors through our core.

The log's IMU, GPS (+ GPA), ARSP and BARO messages become our samples (:mod:`companion.mavlink.dataflash`), fed in
log order to a core from :func:`companion.factory.build_core`, exactly as the daemon would step it on decoded
samples; the new MCAP holds the samples and every output (``/nav/estimate``, ``/diagnostics``, ...), on the
autopilot's boot clock (``time_us`` = the messages' TimeUS; ``log_time`` the same, in ns). There is no MAVLink in
a DataFlash log, so no raw channels. The configuration defaults to the ``ins_ekf`` estimator with the default
``[nav]``; ``--config`` replaces it (e.g. its ``gps_delay_s``: 0.2 s measured on the shared SITL log).
``companion log export`` then gives the estimate as CSV (columns in docs/navigation.md).
"""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

from companion.config import CompanionConfig
from companion.factory import build_core
from companion.logs.layout import LogWriter, Thinning, metadata_for, result_records, sample_records
from companion.logs.mcapio import LogError
from companion.logs.output import new_file
from companion.logs.replay import Progress, ReplayResult
from companion.mavlink.dataflash import read_flight

DATAFLASH_SUFFIXES = (".bin", ".log")


def is_dataflash(path: Path | str) -> bool:
    return Path(path).suffix.lower() in DATAFLASH_SUFFIXES


def dataflash_config() -> CompanionConfig:
    """The configuration a DataFlash replay runs with when none is given: our INS filter, defaults otherwise."""
    config = CompanionConfig()
    return dataclasses.replace(config, nav=dataclasses.replace(config.nav, estimator="ins_ekf"))


def replay_dataflash(src: Path | str, out: Path | str, config: CompanionConfig | None = None,
                     progress: Progress = None) -> ReplayResult:
    """Run the core over the raw sensors of the DataFlash log ``src``; write the samples and outputs to ``out``."""
    config = config or dataflash_config()
    if not Path(src).is_file():
        raise LogError(f"{src}: no such file")
    try:
        flight = read_flight(src)
    except (ValueError, IndexError, KeyError, struct.error) as exc:  # pymavlink's reader on what it cannot parse
        raise LogError(f"{src}: not a DataFlash log we can read ({type(exc).__name__}: {exc})") from exc
    if not flight.samples:
        raise LogError(f"{src}: no IMU, GPS, airspeed or baro samples in it")
    core = build_core(config)
    result = ReplayResult()
    thin = Thinning(config.record.sample_max_hz, config.record.foxglove_hz)
    n = len(flight.samples)
    with new_file(out, src) as f:
        lw = LogWriter(f, 1024 * 1024, metadata_for(config), zstd_level=3)
        for k, sample in enumerate(flight.samples):
            step = core.step(sample)
            log_ns = sample.time_us * 1000
            result.samples += 1
            if thin.sample_due(sample):
                lw.write_many(sample_records(sample), log_ns)
            records = result_records(step, thin.nav_due(step))
            for topic, _ in records:
                result.outputs[topic] = result.outputs.get(topic, 0) + 1
            lw.write_many(records, log_ns)
            if progress is not None and k % 10000 == 0:
                progress(k / n)
        lw.finish()
    if progress is not None:
        progress(1.0)
    return result
