"""The command line: ``companion run --config FILE``, ``companion config check FILE``, ``companion keygen --out FILE``.

Thin: it parses, configures logging and calls the library. Every bad input (a file, a key, a path given on the
command line) ends in one line on stderr and exit 2; paths the daemon will write are checked before it starts.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from companion.errors import CompanionError, ConfigError
from companion.types import LogLevel

if TYPE_CHECKING:
    from companion.config import CompanionConfig


def setup_logging(level: str) -> None:
    """Plain lines when not on a terminal (journald adds its own time); timestamps on a terminal."""
    fmt = "%(levelname)s %(name)s: %(message)s"
    if sys.stderr.isatty():
        fmt = "%(asctime)s " + fmt
    logging.basicConfig(level=level.upper(), format=fmt, stream=sys.stderr, force=True)


def check_writable_file(path: str | Path, what: str) -> Path:
    """A file we will write later: tried now (opened for appending; removed again if it was not there), one line."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what} {path}: is a directory")
    existed = path.exists()
    try:
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot write: {exc.strerror}") from None
    if not existed:
        path.unlink()
    return path


def check_writable_dir(path: str | Path, what: str) -> Path:
    """A directory we will write into: created if missing, and a file tried in it now (one line)."""
    if not str(path).strip():
        raise ConfigError(f"{what} is empty: give a folder (. for this one)")
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot write there: {exc.strerror}") from None
    return path


def _write_summary(path: Path, summary: dict[str, object]) -> None:
    try:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=2)
    except OSError as exc:
        raise ConfigError(f"--summary {path}: cannot write: {exc.strerror}") from None


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from companion.config import LogConfig
    from companion.config_file import load_config
    from companion.service import CompanionService
    from companion.systemd import logs_directory

    summary = check_writable_file(args.summary, "--summary") if args.summary else None
    config = load_config(args.config)
    setup_logging(args.log_level or config.log.level.value)
    service = CompanionService(config)

    def reload_config() -> CompanionConfig:  # SIGHUP: the file again; --log-level still wins over [log] level
        new = load_config(args.config)
        return dataclasses.replace(new, log=LogConfig(LogLevel(args.log_level))) if args.log_level else new

    code = service.run(reload_config)
    logs = logs_directory()  # under systemd (LogsDirectory=companion) the summary goes there unless --summary
    if summary is None and logs is not None:
        summary = logs / "companion-summary.json"
    if summary is not None:
        _write_summary(summary, service.summary())
    return code


def describe_config(config: CompanionConfig) -> str:
    """One line: what a configuration will do."""
    link = config.link
    fc = (f"fc {link.fc_system_id}/{link.fc_component_id or 'any'}" if link.fc_system_id
          else f"fc the first autopilot (locked after {link.fc_lock_heartbeats} heartbeats)")
    gcs = ",".join(str(i) for i in link.gcs_system_ids) or "none"
    signing = config.signing
    sig = (f"signing on (key {signing.key_file}, link id {signing.link_id}, "
           f"{'required' if signing.require else 'not required'})" if signing.key_file else "signing off")
    return (f"link {link.url}, {fc}, gcs {gcs}, {sig}, profile {config.control.profile.value}, "
            f"tracker {config.tracker.kind.value}")


def _config_check(args: argparse.Namespace) -> int:
    """Validate a configuration as the daemon would at start, without opening anything."""
    from companion.config_file import load_config
    from companion.mavlink.signing import load_key
    from companion.mavlink.transport import transport_from_url
    from companion.service import signing_config

    config = load_config(args.file)
    transport_from_url(config.link.url, config.link.baud)  # the URL, its host, port and baud; no socket opened
    signing = signing_config(config)
    if signing is not None:
        load_key(signing.key_path)
    print(f"ok: {args.file}\n{describe_config(config)}")
    return 0


def _keygen(args: argparse.Namespace) -> int:
    from companion.mavlink.signing import generate_key

    passphrase = generate_key(args.out, overwrite=args.force)
    print(f"wrote a MAVLink 2 signing key to {args.out} (mode 0600)\n"
          "load the same key into the flight controller (see docs/signing.md), e.g. over USB with MAVProxy:\n"
          f"  signing setup {passphrase}\n"
          "(MAVProxy sends it as SETUP_SIGNING; ArduPilot and PX4 both take that message.)\n"
          "The passphrase is not stored: keep it secret, and clear it from your terminal history.")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="companion", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the daemon")
    run.add_argument("--config", required=True, help="the daemon's TOML configuration")
    run.add_argument("--log-level", choices=[level.value for level in LogLevel], help="overrides [log] level")
    run.add_argument("--summary", help="write a JSON summary of the run here on exit")
    run.set_defaults(func=_run)
    keygen = sub.add_parser("keygen", help="write a new MAVLink 2 signing key (mode 0600)")
    keygen.add_argument("--out", required=True, help="the key file to write (e.g. in the state directory)")
    keygen.add_argument("--force", action="store_true", help="replace an existing key file")
    keygen.set_defaults(func=_keygen)
    config = sub.add_parser("config", help="work with configuration files")
    config_sub = config.add_subparsers(dest="config_command", required=True)
    check = config_sub.add_parser("check", help="validate a configuration file without starting (exit 0 or 2)")
    check.add_argument("file", help="the daemon's TOML configuration")
    check.set_defaults(func=_config_check)
    from companion.logs.cli import add_log_commands
    from companion.mission_cli import add_mission_commands

    add_log_commands(sub)
    add_mission_commands(sub)
    return parser


def run_command(prog: str, args: argparse.Namespace) -> int:
    """Run a subcommand: our errors and the operating system's (a missing folder, a full disk) become one line and
    exit 2, Ctrl-C exits 130, a closed pipe (``| head``) ends quietly with 141 as SIGPIPE would (shared with
    ``sitl``). ``COMPANION_DEBUG=1`` shows the traceback of an OS error instead."""
    try:
        return int(args.func(args))
    except CompanionError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        with contextlib.suppress(OSError):  # no second error when Python flushes stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        if os.environ.get("COMPANION_DEBUG"):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{prog}: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    return run_command("companion", build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
