"""``sitl run SCENARIO.toml --out DIR [--realtime] [--companion HOST:PORT | --in-process] [--gcs-port PORT]
[--autopilot-only]``."""

from __future__ import annotations

import argparse
import logging
import sys

from companion.cli import check_writable_dir, run_command


def _check_companion(addr: str) -> None:
    """``--companion HOST:PORT``: the port in range, checked before flying (one line)."""
    from companion.mavlink.transport import check_port

    _, _, port = addr.rpartition(":")
    if port.isdigit():
        check_port(int(port), f"--companion {addr}")


def _run(args: argparse.Namespace) -> int:
    out = check_writable_dir(args.out, "--out")
    if args.companion:
        _check_companion(args.companion)
    if args.gcs_port is not None:
        from companion.mavlink.transport import check_port

        check_port(args.gcs_port, f"--gcs-port {args.gcs_port}")
    from sitl.run import Runner, summary_text
    from sitl.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.autopilot_only:
        import dataclasses

        scenario = dataclasses.replace(
            scenario, companion=dataclasses.replace(scenario.companion, engage=False, kill_at_s=None),
            thresholds={k: v for k, v in scenario.thresholds.items()  # no setpoints: nothing of ours to judge
                        if not k.startswith("setpoint") and k != "fallback_s"})
    print(f"sitl: flying {scenario.scenario.name} ({scenario.scenario.duration_s:.0f} s simulated) -> {out}/",
          flush=True)
    runner = Runner(scenario, out, realtime=args.realtime, companion=args.companion, in_process=args.in_process,
                    direct=args.direct, progress=sys.stdout, gcs_port=args.gcs_port, truth_mcap=not args.no_truth_mcap)
    if runner.earlier_logs:
        print(f"sitl: {out} holds {len(runner.earlier_logs)} daemon log(s) of an earlier run: left alone, and not "
              "read for this run's metrics or report", file=sys.stderr, flush=True)
    metrics = runner.run()
    print(summary_text(metrics), flush=True)
    from sitl.run.metrics import daemon_logs

    mcaps = [*([out / "truth.mcap"] if (out / "truth.mcap").exists() else []), *daemon_logs(out, runner.earlier_logs)]
    print(f"sitl: wrote {out / 'metrics.json'}, {out / 'truth.csv'}, {', '.join(str(p) for p in mcaps)}", flush=True)
    if not args.no_report:
        from sitl.run.report import ReportError, write_report

        try:
            print(f"sitl: wrote {write_report(out, scenario, runner.sim.frame, earlier=runner.earlier_logs)}",
                  flush=True)
        except ReportError as exc:  # the flight's verdict stands without its pictures
            print(f"sitl: no report: {exc}", file=sys.stderr, flush=True)
    return 0 if metrics["pass"] else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sitl", description="software-in-the-loop simulator for the companion")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly one scenario with the real companion daemon")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--out", required=True, help="output directory (metrics.json, truth.csv, companion.log)")
    run.add_argument("--realtime", action="store_true", help="pace to the wall clock instead of lockstep")
    run.add_argument("--companion", metavar="HOST:PORT",
                     help="fly against a daemon already listening there (udpin) instead of starting one")
    run.add_argument("--no-truth-mcap", action="store_true",
                     help="write truth.csv only, no truth.mcap (and so no nav.* metrics from the logs)")
    run.add_argument("--no-report", action="store_true",
                     help="skip report.png (the plots need matplotlib, the 'plot' extra)")
    run.add_argument("--in-process", action="store_true",
                     help="run the companion's service in this process on a memory link (no sockets; fast)")
    run.add_argument("--direct", action="store_true",
                     help="--in-process without MAVLink bytes: the messages handed over whole (fastest; no raw "
                          "frames in the logs, no packet faults)")
    run.add_argument("--gcs-port", type=int, metavar="PORT",
                     help="also serve a ground station listening at 127.0.0.1:PORT (udpin), paced to the wall clock")
    run.add_argument("--autopilot-only", action="store_true",
                     help="the companion passive ([companion] engage = false): the flight controller flies "
                     "its own mode (the mission in AUTO: the baseline for the mission metrics)")
    run.add_argument("--log-level", default="warning", choices=["debug", "info", "warning", "error"])
    run.set_defaults(func=_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    return run_command("sitl", args)


if __name__ == "__main__":
    sys.exit(main())
