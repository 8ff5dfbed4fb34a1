"""`companion log info|export|replay|convert|plot` on an in-process SITL flight and on real ArduPlane tlogs."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import pytest
from _mcap_bytes import chunk_spans
from _sitl_flight import flight_config, start_flight

from companion.cli import main
from companion.config import TrackerConfig
from companion.logs.info import log_info
from companion.logs.layout import DIAGNOSTICS
from companion.logs.mcapio import scan
from companion.logs.plot import diagnostic_panels, plot
from companion.logs.replay import compare, recorded_config, replay
from companion.mavlink.tlog import read_tlog
from companion.types import TrackerKind


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("flight")
    cfg = dataclasses.replace(flight_config(d), tracker=TrackerConfig(kind=TrackerKind.EKF))
    f = start_flight(cfg)
    f.fly(40.0)
    f.service.sink.close()
    (path,) = d.glob("*.mcap")
    return path


def test_replay_is_bit_for_bit(flight: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = recorded_config(flight)
    assert cfg is not None and cfg.tracker.kind is TrackerKind.EKF  # the configuration travels in the file
    out = tmp_path / "replayed.mcap"
    res = replay(flight, out)
    assert res.faults == 0 and res.frames_in > 3000
    report = compare(flight, out)
    for topic in ("/nav/estimate", "/guidance/setpoint", "/engagement", "/nav/track"):
        assert report[topic]["recorded"] == report[topic]["replayed"] > 0, topic
    assert all(r["max_abs_diff"] == 0.0 for r in report.values()), report
    assert main(["log", "replay", str(flight), "--out", str(tmp_path / "again.mcap"), "--compare"]) == 0
    assert "/guidance/setpoint" in capsys.readouterr().out


def as_layout_1(src: Path, dst: Path) -> None:
    """Rewrite a log as layout 1 wrote it: a raw message (encoding "mavlink") per read or send, at its own time."""
    from mcap.writer import Writer

    from companion.logs.layout import RAW_ENCODING_V1, raw_entries
    from companion.logs.mcapio import ScanReport, read_metadata, scan

    rep = ScanReport(str(src))
    records = list(scan(src, rep))
    with open(dst, "wb") as f:
        w = Writer(f)
        w.start(profile="companion-nav", library="companion-nav layout 1")
        w.add_metadata("companion", {**read_metadata(src), "layout": "1"})
        channels: dict[str, int] = {}
        messages = []
        for r in records:
            if r.topic not in channels:
                sid = (w.register_schema(r.schema_name, "jsonschema", rep.schemas[r.schema_name])
                       if r.schema_name else 0)
                channels[r.topic] = w.register_channel(r.topic, RAW_ENCODING_V1 if not sid else r.encoding, sid)
            if r.schema_name:
                messages.append((r.log_ns, channels[r.topic], r.publish_ns, r.data))
            else:
                messages += [(t, channels[r.topic], r.publish_ns, d) for t, d in raw_entries(r.encoding, r.log_ns,
                                                                                               r.data)]
        for log_ns, cid, pub, data in sorted(messages, key=lambda m: m[0]):
            w.add_message(cid, log_ns, data, pub)
        w.finish()


def test_a_layout_1_log_still_replays_bit_for_bit_and_counts_the_same(flight: Path, tmp_path: Path) -> None:
    old = tmp_path / "layout1.mcap"
    as_layout_1(flight, old)
    new_info, old_info = log_info(flight), log_info(old)
    counts = {c["topic"]: (c["count"], c["rate_hz"]) for c in new_info["channels"]}
    old_counts = {c["topic"]: (c["count"], c["rate_hz"]) for c in old_info["channels"]}
    assert old_counts == counts and counts["/mavlink/in"][0] > 3000  # frames, at the same rates
    assert old_info["messages"] > new_info["messages"] + 1000  # layout 1: a message per read or send
    out = tmp_path / "replayed.mcap"
    replay(old, out)
    report = compare(flight, out)
    assert report["/nav/estimate"]["recorded"] > 900
    assert all(r["max_abs_diff"] == 0.0 and r["recorded"] == r["replayed"] for r in report.values()), report


def test_replay_with_another_configuration_differs(flight: Path, tmp_path: Path) -> None:
    conf = tmp_path / "tuned.toml"
    conf.write_text("[hold]\nheading_deg = 45.0\nalt_msl_m = 600.0\nairspeed_mps = 14.0\n", encoding="utf-8")
    out = tmp_path / "tuned.mcap"
    assert main(["log", "replay", str(flight), "--out", str(out), "--config", str(conf), "--compare"]) == 0
    report = compare(flight, out)
    assert report["/nav/estimate"]["max_abs_diff"] == 0.0  # the estimate does not depend on the hold
    assert report["/guidance/setpoint"]["max_abs_diff"] > 0.05  # rad: the setpoints do


def test_info_reports_channels_and_engagement(flight: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", str(flight), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["complete"] and d["lost_bytes"] == 0 and d["recorder_dropped"] == 0
    chans = {c["topic"]: c for c in d["channels"]}
    assert chans["/fc/attitude"]["rate_hz"] == pytest.approx(12.5, rel=0.02)  # 25 Hz thinned to sample_max_hz
    assert chans["/samples/gps"]["rate_hz"] == pytest.approx(5.0, rel=0.05)
    assert chans["/fc/attitude"]["gaps"] == 0
    assert d["duration_s"] == pytest.approx(40.0, abs=0.2)
    (period,) = d["engagement_periods_fc_s"]
    assert period[0] < 5.0 and period[1] == pytest.approx(40.0, abs=0.1)
    assert d["nav_healthy_fraction"] > 0.95
    assert main(["log", "info", str(flight)]) == 0
    assert "complete (footer present)" in capsys.readouterr().out


def test_info_on_a_truncated_file_says_what_was_lost(flight: Path, tmp_path: Path) -> None:
    data = flight.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10])
    whole, part = log_info(flight), log_info(cut)
    assert not part["complete"] and part["lost_bytes"] > 0
    assert 0.4 * whole["messages"] < part["messages"] < 0.7 * whole["messages"]
    assert "truncated" in part["integrity"]
    assert main(["log", "info", str(tmp_path / "missing.mcap")]) == 2


def test_export_writes_one_table_per_channel(flight: Path, tmp_path: Path) -> None:
    assert main(["log", "export", str(flight), "--out", str(tmp_path)]) == 0
    counts = {c["topic"]: c["count"] for c in log_info(flight)["channels"]}
    for topic, n in counts.items():
        with open(tmp_path / (topic.strip("/").replace("/", ".") + ".csv"), newline="") as f:
            rows = list(csv.DictReader(f))
        assert len(rows) == n, topic  # the raw channels: a row per frame, and `log info` counts frames
    with open(tmp_path / "nav.estimate.csv", newline="") as f:
        row = next(csv.DictReader(f))
    assert {"log_time_ns", "publish_time_ns", "lat_deg", "pos_ned_m.0", "origin.datum"} <= set(row)
    assert int(row["publish_time_ns"]) == int(row["time_us"]) * 1000
    with open(tmp_path / "mavlink.out.csv", newline="") as f:
        ids = {int(r["msg_id"]) for r in csv.DictReader(f)}
    assert {0, 76, 82} <= ids  # heartbeat, COMMAND_LONG (stream requests), SET_ATTITUDE_TARGET


def test_plot_writes_pngs(flight: Path, tmp_path: Path) -> None:
    assert main(["log", "plot", str(flight), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {"ground_track.png", "altitude.png", "airspeed.png", "attitude.png"} <= names
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_convert_and_replay_a_real_arduplane_tlog(shared_data: Path, tmp_path: Path) -> None:
    tlog = shared_data / "arduplane-sitl-skeleton-hold.tlog"
    out = tmp_path / "conv.mcap"
    assert main(["log", "convert", str(tlog), "--out", str(out)]) == 0
    d = log_info(out)
    chans = {c["topic"]: c["count"] for c in d["channels"]}
    vehicle_attitudes = sum(1 for _, m in read_tlog(tlog) if m.get_type() == "ATTITUDE" and m.get_srcComponent() == 1)
    assert chans["/fc/attitude"] == vehicle_attitudes > 2000
    assert "/guidance/setpoint" not in chans  # convert decodes; it does not fly
    # replay flies the core over it: with the daemon's configuration of that flight it engages and commands
    conf = tmp_path / "hold.toml"
    conf.write_text("[control]\nsetpoint_rate_hz = 20.0\n[hold]\nheading_deg = 90.0\nalt_msl_m = 684.0\n"
                    "airspeed_mps = 22.0\nthrust_trim = 0.5\n", encoding="utf-8")
    replayed = tmp_path / "replayed.mcap"
    assert main(["log", "replay", str(tlog), "--out", str(replayed), "--config", str(conf)]) == 0
    chans = {c["topic"]: c["count"] for c in log_info(replayed)["channels"]}
    sent = sum(1 for _, m in read_tlog(tlog) if m.get_type() == "SET_ATTITUDE_TARGET")
    assert sent > 1000 and math.isclose(chans["/guidance/setpoint"], sent, rel_tol=0.25)


def test_progress_bars_go_to_stderr_only_when_asked(flight: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from companion.logs import mcapio

    step = mcapio.PROGRESS_EVERY_BYTES
    mcapio.PROGRESS_EVERY_BYTES = 1024  # our test flight is small
    try:
        assert main(["log", "info", str(flight)]) == 0
        assert "reading [" not in capsys.readouterr().err  # not a terminal, not asked
        assert main(["log", "info", str(flight), "--progress"]) == 0
        err = capsys.readouterr().err
        assert "reading [" in err and err.endswith("100%\n")  # it ends full
    finally:
        mcapio.PROGRESS_EVERY_BYTES = step


def test_the_ins_ekf_records_its_diagnostics_and_replays_bit_for_bit(tmp_path: Path) -> None:
    from companion.config import NavConfig

    cfg = dataclasses.replace(flight_config(tmp_path), nav=dataclasses.replace(NavConfig(), estimator="ins_ekf"))
    f = start_flight(cfg)
    f.fly(30.0)
    f.service.sink.close()
    (path,) = tmp_path.glob("*.mcap")
    out = tmp_path / "replayed.mcap"
    replay(path, out)
    report = compare(path, out)
    assert report["/diagnostics"]["recorded"] == report["/diagnostics"]["replayed"] > 500  # innovations and all
    assert report["/nav/estimate"]["recorded"] > 500
    assert all(r["max_abs_diff"] == 0.0 for r in report.values()), report
    # `log plot`: the filter's ~50 diagnostics in two figures of a few panels with legends, not one panel each
    keys = {k for r in scan(path, topics=frozenset((DIAGNOSTICS,))) for k in r.json()["values"]}
    nav_keys = {k for k in keys if k.startswith("nav.")}
    assert len(nav_keys) >= 45
    panels = diagnostic_panels(keys)
    placed = [k for p in panels for k in p.keys]
    assert sorted(placed) == sorted(keys)  # each key in exactly one panel
    nav_panels = [p for p in panels if any(k in nav_keys for k in p.keys)]
    assert {p.figure for p in nav_panels} == {"nav_innovations.png", "nav_state.png"}
    assert len(nav_panels) <= 18 and max(len(p.keys) for p in panels) <= 8
    assert {k for p in panels if p.title.startswith("test ratios") for k in p.keys} == {
        "nav.tr_gps_vel", "nav.tr_gps_pos", "nav.tr_gps_hgt", "nav.tr_tas", "nav.tr_beta", "nav.tr_baro"}
    written = {p.name for p in plot(path, tmp_path / "plots")}
    assert {"nav_innovations.png", "nav_state.png"} <= written


def _log_with_a_damaged_raw_block(path: Path) -> None:
    from companion.config import CompanionConfig
    from companion.logs.layout import RAW_IN, LogWriter, metadata_for
    from companion.logs.rawblock import encode_block

    good = encode_block(1000, [(1000, bytes([0xFD, 2, 0, 0, 0, 1, 1, 30, 0, 0, 5, 6, 7, 8]))])
    with path.open("wb") as f:
        lw = LogWriter(f, metadata=metadata_for(CompanionConfig()))
        lw.write_raw_block(RAW_IN, good, 1000, 1)
        lw.write_raw_block(RAW_IN, good[:-3], 2000, 2)  # a block whose bytes stop short (chunk CRC intact)
        lw.write_raw_block(RAW_IN, good, 3000, 3)
        lw.finish()


def test_info_on_a_damaged_raw_block_counts_it_and_reads_on(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # GIVEN a log whose second raw block is damaged
    path = tmp_path / "damaged.mcap"
    _log_with_a_damaged_raw_block(path)
    # WHEN log info reads it THEN the damaged block is reported, the others' frames counted, no traceback
    d = log_info(path)
    assert d["damaged_raw_blocks"] == 1
    (raw,) = [c for c in d["channels"] if c["topic"] == "/mavlink/in"]
    assert raw["count"] == 2
    assert main(["log", "info", str(path)]) == 0
    assert "1 raw block damaged" in capsys.readouterr().out


def test_replay_and_export_of_a_damaged_raw_block_fail_with_one_clear_line(tmp_path: Path,
                                                                           capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "damaged.mcap"
    _log_with_a_damaged_raw_block(path)
    for argv in (["log", "replay", str(path), "--out", str(tmp_path / "r.mcap")],
                 ["log", "export", str(path), "--out", str(tmp_path / "csv")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "damaged raw block" in err and "/mavlink/in" in err and "Traceback" not in err


def test_a_damaged_chunk_is_skipped_and_the_rest_of_the_flight_read(flight: Path, tmp_path: Path) -> None:
    # GIVEN the flight's log with one bit flipped inside a chunk in its first half (an SD card's doing)
    spans = chunk_spans(flight)
    assert len(spans) > 10
    start, end = spans[len(spans) // 3]
    data = bytearray(flight.read_bytes())
    data[end - 20] ^= 0x10
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    # THEN every other chunk is read: the messages after the damage too, and log info says where it was
    whole, part = log_info(flight), log_info(damaged)
    assert whole["messages"] - 300 < part["messages"] < whole["messages"]
    assert part["lost_bytes"] > 0 and "1 damaged chunk skipped" in part["integrity"] and f"byte {start}" in part[
        "integrity"]
    assert max(r.log_ns for r in scan(damaged)) == max(r.log_ns for r in scan(flight))


def test_replay_refuses_to_write_over_its_input(flight: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    copy = tmp_path / "flight.mcap"
    copy.write_bytes(flight.read_bytes())
    link = tmp_path / "link.mcap"
    link.symlink_to(copy)
    for out in (copy, link):
        assert main(["log", "replay", str(copy), "--out", str(out)]) == 2
        assert "would be overwritten" in capsys.readouterr().err
    assert copy.read_bytes() == flight.read_bytes()


def test_a_failed_replay_or_conversion_leaves_no_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    damaged = tmp_path / "damaged.mcap"
    _log_with_a_damaged_raw_block(damaged)  # fails after the new log's first chunks were written
    not_tlog = tmp_path / "random.tlog"
    not_tlog.write_bytes(bytes(range(256)) * 40)
    for argv in (["log", "replay", str(damaged), "--out", str(tmp_path / "a.mcap")],
                 ["log", "convert", str(not_tlog), "--out", str(tmp_path / "b.mcap")]):
        assert main(argv) == 2
        assert "Traceback" not in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["damaged.mcap", "random.tlog"]  # nor a .partial


def test_bad_input_and_output_paths_give_one_line(flight: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    foreign = tmp_path / "foreign.mcap"  # another tool's file, with a /nav/estimate that is not ours
    with open(foreign, "wb") as f:
        from mcap.writer import Writer

        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/nav/estimate", "json", sid)
        w.add_message(cid, 1, b'{"lat": 1.0}', 1)
        w.add_message(cid, 2, b"not json", 2)
        w.finish()
    cases = [
        (["log", "info", str(foreign)], "cannot read it"),
        (["log", "plot", str(foreign), "--out", str(tmp_path / "png")], "cannot read it"),
        (["log", "replay", str(flight), "--out", str(tmp_path / "no" / "such" / "x.mcap")], "no folder"),
        (["log", "export", str(flight), "--out", str(flight)], "is a file, not a folder"),
        (["log", "replay", str(tmp_path / "missing.bin"), "--out", str(tmp_path / "x.mcap")], "no such file"),
    ]
    for argv, said in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert said in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, (argv, err)


def test_compare_with_nothing_to_compare_fails(flight: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    # GIVEN a log that holds MAVLink but none of the core's outputs (the simulator's side of a flight, say)
    from companion.config import CompanionConfig
    from companion.logs.layout import RAW_IN, LogWriter, metadata_for

    bare = tmp_path / "bare.mcap"
    with open(bare, "wb") as f:
        lw = LogWriter(f, 1 << 20, metadata_for(CompanionConfig()))
        for r in scan(flight, topics=frozenset((RAW_IN,))):
            lw.write_raw_block(RAW_IN, r.data, r.log_ns, r.publish_ns // 1000)
        lw.finish()
    assert main(["log", "replay", str(bare), "--out", str(tmp_path / "r.mcap"), "--compare"]) == 1
    assert "nothing was compared" in capsys.readouterr().err


def test_info_runs_the_fc_clock_on_across_a_reboot(tmp_path: Path) -> None:
    # GIVEN 10 s of the FC's attitude at 12.5 Hz, a reboot (its clock back from 10.0 to 1.0 s), 10 s more
    from companion.config import CompanionConfig
    from companion.logs.layout import SAMPLE_TOPICS, LogWriter, metadata_for
    from companion.types import FcAttitude, FcReboot

    path = tmp_path / "reboot.mcap"
    with open(path, "wb") as f:
        lw = LogWriter(f, 1 << 20, metadata_for(CompanionConfig()))
        for k in range(125):
            lw.write(SAMPLE_TOPICS[FcAttitude], FcAttitude(k * 80_000, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0)), k * 80_000_000)
        lw.write(SAMPLE_TOPICS[FcReboot], FcReboot(1_000_000, 10_000_000), 10_000_000_000)
        for k in range(125):
            t_us, log_ns = 1_000_000 + k * 80_000, 10_000_000_000 + k * 80_000_000
            lw.write(SAMPLE_TOPICS[FcAttitude], FcAttitude(t_us, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0)), log_ns)
        lw.finish()
    d = log_info(path)
    # THEN the span, the rate and the reboot are the flight's, not those of an FC clock that went back
    (att,) = [c for c in d["channels"] if c["topic"] == "/fc/attitude"]
    assert att["rate_hz"] == pytest.approx(12.5, rel=0.01) and att["gaps"] == 0
    assert d["fc_time_s"] == pytest.approx([0.0, 19.92]) and d["fc_reboots_s"] == [10.0]


def test_replay_config_changes_only_the_keys_it_sets(flight: Path, tmp_path: Path) -> None:
    # GIVEN a configuration file with one key, which changes no output (the recording used an EKF tracker and a
    # hold that are not the defaults)
    conf = tmp_path / "one-key.toml"
    conf.write_text("[record]\nzstd_level = 5\n", encoding="utf-8")
    out = tmp_path / "again.mcap"
    assert main(["log", "replay", str(flight), "--out", str(out), "--config", str(conf)]) == 0
    # THEN the replay ran with the recorded configuration but for that key: every output the same
    report = compare(flight, out)
    assert report["/nav/track"]["recorded"] > 0
    assert all(r["max_abs_diff"] == 0.0 for r in report.values()), report
    assert recorded_config(out).record.zstd_level == 5  # type: ignore[union-attr]


def test_plot_of_a_log_with_nothing_to_plot_fails_with_one_line(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        from mcap.writer import Writer

        w = Writer(f)
        w.start()
        cid = w.register_channel("/camera/status", "json", 0)
        w.add_message(cid, 1, b'{"ok": true}', 1)
        w.finish()  # type: ignore[no-untyped-call]
    assert main(["log", "plot", str(other), "--out", str(tmp_path / "png")]) == 2
    assert "nothing to plot" in capsys.readouterr().err
    assert not (tmp_path / "png").exists()  # no folder of blank figures


def test_json_on_every_path_and_a_note_on_tables_of_another_export(flight: Path, tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", "--json", str(tmp_path / "missing.mcap")]) == 2
    out = capsys.readouterr()
    assert "No such file" in json.loads(out.out)["error"]
    tables = tmp_path / "tables"
    tables.mkdir()
    (tables / "old.flight.csv").write_text("a\n1\n", encoding="utf-8")
    assert main(["log", "export", str(flight), "--out", str(tables)]) == 0
    assert "1 table(s) this export did not write" in capsys.readouterr().err
    assert (tables / "old.flight.csv").exists()  # left alone


def test_integrity_of_a_file_cut_in_its_last_bytes_and_of_an_empty_one(flight: Path, tmp_path: Path,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(flight.read_bytes()[:-4])  # inside the magic after the footer
    d = log_info(cut)
    assert not d["complete"] and "truncated: 4 bytes" in d["integrity"]
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert main(["log", "info", str(empty)]) == 2
    assert "an empty file" in capsys.readouterr().err


def test_info_config_prints_the_recorded_configuration_as_a_file_that_loads_it_again(
        flight: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from companion.config_file import load_config

    assert main(["log", "info", "--config", str(flight)]) == 0
    conf = tmp_path / "recorded.toml"
    conf.write_text(capsys.readouterr().out, encoding="utf-8")
    assert load_config(conf) == recorded_config(flight)  # every key, the tracker and the hold the test flight used
    # and as a --config for a replay it changes nothing
    out = tmp_path / "again.mcap"
    assert main(["log", "replay", str(flight), "--out", str(out), "--config", str(conf)]) == 0
    assert all(r["max_abs_diff"] == 0.0 for r in compare(flight, out).values())


def test_info_on_another_writers_file_out_of_time_order_spans_its_earliest_to_latest(tmp_path: Path) -> None:
    # GIVEN another writer's file, its messages not in log-time order (MCAP allows it): 0.0 .. 9.9 s, shuffled
    from mcap.writer import Writer

    path = tmp_path / "shuffled.mcap"
    times = [(k * 37) % 100 for k in range(100)]  # every 0.1 s step once, out of order
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/camera/status", "json", 0)
        for k in times:
            w.add_message(cid, 1_000_000_000 + k * 100_000_000, b'{"ok": true}', k * 100_000_000)
        w.finish()  # type: ignore[no-untyped-call]
    d = log_info(path)
    # THEN the duration and the channel's rate come from its earliest and latest message, not its first and last
    assert d["duration_s"] == pytest.approx(9.9)
    (cam,) = d["channels"]
    assert cam["rate_hz"] == pytest.approx(99 / 9.9)
    assert d["fc_time_s"] == pytest.approx([0.0, 9.9])


def test_info_times_the_raw_frames_on_the_fc_clock_like_a_sitl_flown_faster_than_real_time(tmp_path: Path) -> None:
    # GIVEN a log as a lockstep SITL writes it at 20x real time: 20 s of FC time in 1 s of local time, a read of two
    # frames every 20 ms of FC time, none for 2 s of FC time (0.1 s local) from 10 s on; chunks closed every 0.75 s
    # of local time (15 s of FC time) and 10 s of the FC's attitude
    from companion.config import CompanionConfig
    from companion.logs.layout import RAW_IN, SAMPLE_TOPICS, LogWriter, metadata_for
    from companion.mavlink.dialect import mavlink
    from companion.types import FcAttitude

    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = bytes(fc.heartbeat_encode(1, 12, 0, 0, 4).pack(fc))  # a whole HEARTBEAT frame
    path = tmp_path / "sitl.mcap"
    with open(path, "wb") as f:
        lw = LogWriter(f, 1 << 20, metadata_for(CompanionConfig()))
        closed = 0
        for k in range(1000):
            t_us = k * 20_000
            if 10_000_000 <= t_us < 12_000_000:
                continue
            log_ns = 1_000_000_000 + t_us * 1000 // 20
            lw.write_raw(RAW_IN, frame + frame, log_ns, max(t_us - 20_000, 0))  # the FC time known before the read
            if k % 4 == 0:
                lw.write(SAMPLE_TOPICS[FcAttitude], FcAttitude(t_us, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0)), log_ns)
            if log_ns - 1_000_000_000 >= (closed + 1) * 750_000_000:
                lw.close_chunk()
                closed += 1
        lw.finish()
    d = log_info(path)
    # THEN the raw channel's rate and gap are per FC second, as the typed channel's, not 20x them
    (raw,) = [c for c in d["channels"] if c["topic"] == RAW_IN]
    assert raw["count"] == 2 * 900
    assert raw["rate_hz"] == pytest.approx((2 * 900 - 1) / 19.98, rel=0.01)
    assert raw["gaps"] == 1 and raw["largest_gap_s"] == pytest.approx(2.02, abs=0.01)
    (att,) = [c for c in d["channels"] if c["topic"] == "/fc/attitude"]
    assert att["rate_hz"] == pytest.approx(224 / 19.92) and att["gaps"] == 1


def test_a_tlog_conversion_shows_its_progress(shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    from companion.mavlink import tlog

    monkeypatch.setattr(tlog, "PROGRESS_EVERY_BYTES", 64 * 1024, raising=False)  # the recording is 0.8 MB
    src = shared_data / "arduplane-sitl-skeleton-hold.tlog"
    assert main(["log", "convert", str(src), "--out", str(tmp_path / "c.mcap"), "--progress"]) == 0
    err = capsys.readouterr().err
    assert "converting [" in err and err.count("%") > 3 and err.endswith("100%\n")
