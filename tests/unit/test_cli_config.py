"""Every bad input to the CLIs ends in one line and a non-zero exit, never a traceback; `companion config check`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from companion.cli import main
from companion.config import parse_config
from companion.errors import ConfigError
from companion.mavlink.signing import generate_key


def check(tmp_path: Path, text: str | bytes, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    path = tmp_path / "companion.toml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    code = main(["config", "check", str(path)])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(code: int, err: str) -> str:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_config_check_ok_prints_the_file_and_a_one_line_summary(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = check(tmp_path, '[link]\nurl = "udpin::14551"\nfc_system_id = 1\ngcs_system_ids = [255]\n',
                           capsys)
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == f"ok: {tmp_path / 'companion.toml'}"
    assert lines[1] == ("link udpin::14551, fc 1/any, gcs 255, signing off, profile arduplane, tracker none")
    assert len(lines) == 2


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (f"[hold]\nalt_msl_m = {'9' * 400}\n", "hold.alt_msl_m = <an integer of about 400 digits>: too large"),
        (f"[link]\nbaud = {'9' * 30}\n", "above the maximum"),
        (f"[link]\nbaud = {'9' * 5000}\n", "not a usable TOML document"),  # beyond int()'s digit limit
        (b"[link]\nurl = \"udpin:\xff\xfe:1\"\n", "not UTF-8 text (byte 0xff on line 2)"),
        ('[link]\nurl = "udpin:127.0.0.1:70000"\n', "port 70000 is out of range 1..65535"),
        ('[link]\nurl = "tcp:127.0.0.1:0"\n', "port 0 is out of range"),
        ('[link]\nurl = "/dev/ttyACM0,99999999"\n', "baud 99999999 is out of range"),
        ('[link]\nurl = "udpout::14550"\n', "the host is missing"),
        ("[link]\nreconnect_min_s = 5.0\nreconnect_max_s = 2.0\n", "reconnect_min_s = 5 is above link.reconnect_max_s"),
        ("[hold]\npitch_min_deg = 0.0\npitch_max_deg = 0.0\n", "pitch_min_deg must be below hold.pitch_max_deg"),
        ("[link]\nfc_component_id = 1\n", "needs link.fc_system_id too"),
        ("[link]\nfc_system_id = 255\ngcs_system_ids = [255]\n", "contains the flight controller's system id"),
        ("[link]\ngcs_system_ids = [0]\n", "link.gcs_system_ids[0] = 0: below the minimum"),
        ('[link]\ngcs_system_ids = ["x"]\n', "not an integer"),
        ('[signing]\nkey_file = "missing.key"\n[paths]\nstate_dir = "/nonexistent"\n', "no such file"),
        ('[signing]\nkey_file = "k"\nallow_unsigned = ["NOT_A_MESSAGE"]\n', "is not a MAVLink message name"),
        ('[signing]\nlink_id = 256\n', "signing.link_id = 256: above the maximum"),
    ],
)
def test_config_check_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str | bytes,
                                          needle: str) -> None:
    code, out, err = check(tmp_path, text, capsys)
    assert out == ""
    assert needle in one_error_line(code, err)


def test_config_check_with_a_signing_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    generate_key(tmp_path / "signing.key")
    code, out, _ = check(tmp_path, f'[signing]\nkey_file = "signing.key"\nlink_id = 7\n[paths]\nstate_dir = '
                                   f'"{tmp_path}"\n', capsys)
    assert code == 0
    assert "signing on (key signing.key, link id 7, required)" in out
    (tmp_path / "signing.key").chmod(0o644)
    code, _, err = check(tmp_path, f'[signing]\nkey_file = "signing.key"\n[paths]\nstate_dir = "{tmp_path}"\n',
                         capsys)
    assert "lets group or others read it" in one_error_line(code, err)


def test_related_keys_are_checked_in_parse_config_too() -> None:
    with pytest.raises(ConfigError, match="reconnect_min_s"):
        parse_config({"link": {"reconnect_min_s": 9.0, "reconnect_max_s": 8.0}})
    cfg = parse_config({"link": {"reconnect_min_s": 8.0, "reconnect_max_s": 8.0, "gcs_system_ids": [255, 254]}})
    assert cfg.link.gcs_system_ids == (255, 254)


def test_run_checks_the_summary_path_before_starting(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text('[link]\nurl = "udpin:127.0.0.1:0"\n', encoding="utf-8")
    for bad, needle in ((tmp_path / "no" / "such" / "dir" / "s.json", "No such file or directory"),
                        (tmp_path, "is a directory")):
        code = main(["run", "--config", str(cfg), "--summary", str(bad)])
        assert needle in one_error_line(code, capsys.readouterr().err)


def test_sitl_out_and_companion_port_are_checked_before_flying(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    scenario = Path(__file__).resolve().parents[2] / "sitl" / "scenarios" / "heading-hold.toml"
    for extra, needle in ((["--out", str(blocker / "out")], "--out"), (["--out", ""], "--out is empty"),
                          (["--out", str(tmp_path / "o"), "--companion", "127.0.0.1:99999"],
                           "port 99999 is out of range")):
        proc = subprocess.run([sys.executable, "-m", "sitl", "run", str(scenario), *extra], check=False,
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert needle in proc.stderr and "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def test_the_example_configuration_checks_ok(capsys: pytest.CaptureFixture[str]) -> None:
    example = Path(__file__).resolve().parents[2] / "systemd" / "companion.toml"
    assert main(["config", "check", str(example)]) == 0
    assert "fc 1/any" in capsys.readouterr().out
