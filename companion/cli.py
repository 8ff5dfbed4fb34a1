"""The command line: ``companion run --config FILE``. Thin: it parses, configures logging and calls the library."""

from __future__ import annotations

import argparse
import json
import logging
import sys

from companion.errors import CompanionError
from companion.types import LogLevel


def setup_logging(level: str) -> None:
    """Plain lines when not on a terminal (journald adds its own time); timestamps on a terminal."""
    fmt = "%(levelname)s %(name)s: %(message)s"
    if sys.stderr.isatty():
        fmt = "%(asctime)s " + fmt
    logging.basicConfig(level=level.upper(), format=fmt, stream=sys.stderr, force=True)


def _run(args: argparse.Namespace) -> int:
    from companion.config_file import load_config
    from companion.service import CompanionService

    config = load_config(args.config)
    setup_logging(args.log_level or config.log.level.value)
    service = CompanionService(config)
    code = service.run()
    if args.summary:
        with open(args.summary, "w", encoding="utf-8") as f:
            json.dump(service.summary(), f, indent=2)
    return code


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
    from companion.logs.cli import add_log_commands

    add_log_commands(sub)
    return parser


def run_command(prog: str, args: argparse.Namespace) -> int:
    """Run a subcommand: our errors become one line and exit 2, Ctrl-C exits 130 (shared with ``sitl``)."""
    try:
        return int(args.func(args))
    except CompanionError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def main(argv: list[str] | None = None) -> int:
    return run_command("companion", build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
