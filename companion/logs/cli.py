"""``companion log info|export|replay|convert|plot``: the subcommands' parsers and handlers (docs/logs.md).

Kept apart from :mod:`companion.cli`, which only calls :func:`add_log_commands`. Progress bars go to stderr, only on
a terminal or with ``--progress``.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.errors import CompanionError
from companion.logs.mcapio import LogError

# what a file's content (another tool's MCAP, a damaged record that passed its CRC, bad metadata) can raise in the
# readers: one line naming the file, not a traceback
_CONTENT_ERRORS = (ValueError, KeyError, IndexError, TypeError, AttributeError, OverflowError, struct.error)


def _reading(func: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        try:
            return _one_line(func, args)
        except (CompanionError, OSError) as exc:
            if getattr(args, "json", False):  # a script reading stdout gets JSON on every path
                print(json.dumps({"file": str(args.file), "error": str(exc)}))
            raise
    return run


def _one_line(func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    try:
        return func(args)
    except _CONTENT_ERRORS as exc:
        if os.environ.get("COMPANION_DEBUG"):
            raise
        raise LogError(f"{args.file}: cannot read it: {type(exc).__name__}: {exc} "
                       "(COMPANION_DEBUG=1 shows where)") from exc


class _Progress:
    """A progress bar on stderr."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.shown = False

    def __call__(self, fraction: float) -> None:
        width = 30
        done = round(max(0.0, min(fraction, 1.0)) * width)
        sys.stderr.write(f"\r{self.label} [{'#' * done}{'.' * (width - done)}] {100 * fraction:3.0f}%")
        sys.stderr.flush()
        self.shown = True

    def end(self) -> None:
        if self.shown:
            self(1.0)  # done: the bar ends full (the reports come every MiB read)
            sys.stderr.write("\n")


def _progress(args: argparse.Namespace, label: str) -> _Progress | None:
    return _Progress(label) if args.progress or sys.stderr.isatty() else None


def _log_info(args: argparse.Namespace) -> int:
    from companion.logs.info import info_json, info_text, log_info

    if args.config:
        from companion.config_file import config_toml
        from companion.logs.replay import recorded_config

        config = recorded_config(args.file)
        if config is None:
            raise LogError(f"{args.file}: no recorded configuration in it (not a log of our daemon's?)")
        print(f"# the configuration {args.file} was recorded with (a file for companion run --config, or to edit\n"
              "# for log replay --config: the keys you keep there replace the recorded ones)\n" + config_toml(config),
              end="")
        return 0
    bar = _progress(args, "reading")
    d = log_info(args.file, bar)
    if bar:
        bar.end()
    print(info_json(d) if args.json else info_text(d))
    return 0


def _log_export(args: argparse.Namespace) -> int:
    from companion.logs.export import export

    bar = _progress(args, "exporting")
    out = Path(args.out)
    before = {p.name for p in out.glob(f"*.{args.format}")} if out.is_dir() else set()
    files = export(args.file, args.out, args.format, bar)
    if bar:
        bar.end()
    print(f"{len(files)} tables in {args.out}")
    others = before - {p.name for p in files}
    if others:  # another flight's tables beside these would pass for this one's: said, left alone
        print(f"note: {args.out} also holds {len(others)} table(s) this export did not write (another log's?), "
              f"e.g. {sorted(others)[0]}", file=sys.stderr)
    return 0


def _log_replay(args: argparse.Namespace) -> int:
    from companion.logs.dataflash_replay import dataflash_config, is_dataflash, replay_dataflash
    from companion.logs.replay import compare, compare_text, recorded_config, replay

    dataflash = is_dataflash(args.file)
    config = None
    if args.config:  # its keys over the configuration the replay would run with otherwise
        from companion.config import CompanionConfig
        from companion.config_file import load_config

        tlog = str(args.file).lower().endswith(".tlog")
        base = dataflash_config() if dataflash else None if tlog else recorded_config(args.file)
        config = load_config(args.config, base or CompanionConfig())
    bar = _progress(args, "replaying")
    res = replay_dataflash(args.file, args.out, config, bar) if dataflash else replay(args.file, args.out, config, bar)
    if bar:
        bar.end()
    print(f"replayed {res.frames_in} frames, {res.samples} samples ({res.faults} faults) into {args.out}")
    if res.source is not None and (res.source.damaged_chunks or not res.source.complete):
        # what could not be read was not replayed: a comparison covers the rest only
        print(f"note: {args.file}: {res.source.lost_text()}", file=sys.stderr)
    if args.compare:
        if str(args.file).lower().endswith(".tlog") or dataflash:
            print("--compare: a .tlog or DataFlash log holds no recorded outputs of ours to compare with")
        else:
            report = compare(args.file, args.out)
            print(compare_text(report))
            if not any(r["recorded"] for r in report.values()):
                print(f"--compare: {args.file} holds none of the core's outputs: nothing was compared",
                      file=sys.stderr)
                return 1
            if args.config is None and any(r["max_abs_diff"] != 0.0 for r in report.values()):
                print("replay differs from the recording with the same configuration", file=sys.stderr)
                return 1
    return 0


def _log_convert(args: argparse.Namespace) -> int:
    from companion.logs.replay import replay

    bar = _progress(args, "converting")
    res = replay(args.file, args.out, None, bar, run_core=False)
    if bar:
        bar.end()
    print(f"converted {res.frames_in} frames into {res.samples} samples: {args.out}")
    return 0


def _log_plot(args: argparse.Namespace) -> int:
    from companion.logs.plot import plot

    bar = _progress(args, "reading")
    files = plot(args.file, args.out, bar, args.truth)
    if bar:
        bar.end()
    print("\n".join(str(f) for f in files))
    return 0


def add_log_commands(sub: Any) -> None:
    """Add ``log`` and its subcommands to the ``companion`` parser's subparsers."""
    logp = sub.add_parser("log", help="inspect, plot, export, replay and convert flight logs")
    logs = logp.add_subparsers(dest="log_command", required=True)

    def add(name: str, help_text: str, func: Any, out: str | None, what: str = "the flight log (.mcap)"
            ) -> argparse.ArgumentParser:
        p: argparse.ArgumentParser = logs.add_parser(name, help=help_text)
        p.add_argument("file", help=what)
        if out:
            p.add_argument("--out", required=True, help=out)
        p.add_argument("--progress", action="store_true", help="show a progress bar even when not on a terminal")
        p.set_defaults(func=_reading(func))
        return p

    info = add("info", "channels, counts, rates, gaps, drops, engagement periods (works on a truncated file)",
               _log_info, None)
    info.add_argument("--json", action="store_true", help="print JSON")
    info.add_argument("--config", action="store_true",
                      help="print the configuration the log was recorded with, as a configuration file")
    export = add("export", "one table per channel", _log_export, "folder for the tables")
    export.add_argument("--format", choices=["csv", "parquet"], default="csv")
    replay = add("replay", "re-run the core over the recorded MAVLink and write a new log", _log_replay,
                 "the new .mcap", "the flight log (.mcap), a MAVLink .tlog or an ArduPilot DataFlash .bin/.log "
                 "(its raw IMU/GPS/ARSP/BARO; the ins_ekf estimator unless --config)")
    replay.add_argument("--config", help="replay with the keys of this configuration file over the recorded "
                        "configuration (the rest as recorded)")
    replay.add_argument("--compare", action="store_true",
                        help="print the largest difference per output channel (exit 1 if any, without --config)")
    add("convert", "a MAVLink .tlog into our layout (decoded samples and raw frames)", _log_convert, "the .mcap",
        "a MAVLink .tlog")
    plot = add("plot", "PNG figures: track, altitude, airspeed, attitude, diagnostics", _log_plot,
               "folder for the PNGs")
    plot.add_argument("--truth", type=Path, help="the simulator's truth.mcap (default: one beside FILE, if any)")
