"""Truncated and corrupt logs: a clear error naming the byte offset; what precedes replays."""

import json
import shutil

import pytest

from offboard.cli import main
from offboard.logs.format import LogTruncated
from offboard.logs.reader import OwnLog
from offboard.logs.replay import replay, resolve_config
from offboard.logs.sources import open_log

pytestmark = pytest.mark.unit  # files and the controller only: no SITL, no sockets


def _copy(flight, tmp_path):
    dst = tmp_path / "log"
    shutil.copytree(flight[0], dst)
    return dst


def _line_starts(data: bytes):
    starts = [0]
    for i, b in enumerate(data):
        if b == 10:
            starts.append(i + 1)
    return starts[:-1]


def test_truncated_own_log_names_the_offset_and_replays_the_rest(flight, tmp_path, capsys):
    d = _copy(flight, tmp_path)
    f = d / "flight.jsonl"
    data = f.read_bytes()
    starts = _line_starts(data)
    cut_line = starts[len(starts) * 3 // 5]
    f.write_bytes(data[: cut_line + 25])  # a crash in the middle of writing a record
    n_obs_before = data[:cut_line].count(b'["o",')
    src = open_log(d)
    res = replay(src, resolve_config(src, None))
    assert isinstance(src.error, LogTruncated) and src.error.offset == cut_line
    assert f"byte {cut_line}" in str(src.error)
    assert res.samples == n_obs_before and res.mismatches == 0 and res.commands_compared > 300
    assert main(["replay", str(d), "--json", str(tmp_path / "r.json")]) == 0  # a cut tail is not a failure
    err = capsys.readouterr().err
    assert f"truncated at byte {cut_line}" in err and "Traceback" not in err
    out = json.loads((tmp_path / "r.json").read_text())
    assert out["log_error"]["offset"] == cut_line and out["log_error"]["kind"] == "truncated"


def test_corrupt_own_log_line_stops_there(flight, tmp_path, capsys):
    d = _copy(flight, tmp_path)
    f = d / "flight.jsonl"
    data = f.read_bytes()
    starts = _line_starts(data)
    bad = starts[400]
    end = data.index(b"\n", bad)
    f.write_bytes(data[:bad] + b'["o",1.0,[garbage' + b"x" * (end - bad - 17) + data[end:])
    log = OwnLog(d)
    n = sum(1 for _ in log.events())
    assert n == 399 and log.error.offset == bad and "corrupt record at byte" in str(log.error)
    assert main(["replay", str(d)]) == 2  # a corrupt input file (exit table in offboard/cli.py)
    err = capsys.readouterr().err
    assert f"corrupt record at byte {bad}" in err and "line 401" in err and "Traceback" not in err


def test_truncated_and_corrupt_tlog(flight, tmp_path):
    data = (flight[0] / "mavlink.tlog").read_bytes()
    full = sum(1 for k, _ in open_log(flight[0] / "mavlink.tlog").events() if k == "o")
    # walk the framing to find record starts
    starts, pos = [], 0
    while pos < len(data):
        starts.append(pos)
        pos += 8 + (data[pos + 9] + 12 if data[pos + 8] == 0xFD else data[pos + 9] + 8)
    cut = starts[len(starts) // 2]
    (tmp_path / "cut.tlog").write_bytes(data[: cut + 20])
    src = open_log(tmp_path / "cut.tlog")
    n = sum(1 for k, _ in src.events() if k == "o")
    assert isinstance(src.error, LogTruncated) and src.error.offset == cut and f"byte {cut}" in str(src.error)
    assert 0.4 * full < n < 0.6 * full
    bad = bytearray(data)
    at = starts[len(starts) // 3] + 8
    bad[at] = 0x55
    (tmp_path / "bad.tlog").write_bytes(bytes(bad))
    src = open_log(tmp_path / "bad.tlog")
    n = sum(1 for k, _ in src.events() if k == "o")
    assert src.error.offset == at and not isinstance(src.error, LogTruncated)
    assert "not a MAVLink start byte" in str(src.error) and 0.25 * full < n < 0.4 * full
    bad = bytearray(data)
    bad[at + 12] ^= 0xFF  # a payload byte: the CRC catches it
    (tmp_path / "crc.tlog").write_bytes(bytes(bad))
    src = open_log(tmp_path / "crc.tlog")
    sum(1 for _ in src.events())
    assert src.error is not None and src.error.offset == at and "corrupt packet" in str(src.error)


def test_corrupt_and_truncated_bin(ardu_bin, tmp_path):
    data = bytearray(ardu_bin.read_bytes())
    full = sum(1 for k, _ in open_log(ardu_bin).events() if k == "o")
    bad = bytearray(data)
    bad[1_000_000:1_000_400] = b"\x11" * 400
    (tmp_path / "bad.bin").write_bytes(bytes(bad))
    src = open_log(tmp_path / "bad.bin")
    n = sum(1 for k, _ in src.events() if k == "o")
    # DataFlash has no checksum: the damage is found at the first record start inside it
    assert src.error is not None and 1_000_000 <= src.error.offset < 1_000_400 and not isinstance(src.error, LogTruncated)
    assert f"corrupt at byte {src.error.offset}" in str(src.error) and 0.4 * full < n < 0.6 * full
    (tmp_path / "cut.bin").write_bytes(bytes(data[:1_200_001]))
    src = open_log(tmp_path / "cut.bin")
    n = sum(1 for k, _ in src.events() if k == "o")
    assert isinstance(src.error, LogTruncated) and 1_199_000 < src.error.offset <= 1_200_001 and n > 0.55 * full


def test_unknown_and_missing_files_are_clear_errors(tmp_path, capsys):
    (tmp_path / "junk.tlog").write_bytes(b"hello world, not a log at all")
    assert main(["replay", str(tmp_path / "junk.tlog")]) == 2
    assert main(["replay", str(tmp_path / "nope.ulg")]) == 2
    assert main(["replay", str(tmp_path / "junk.tlog"), "--camera", "virtual", "--target-ned", "1,2"]) == 2
    err = capsys.readouterr().err
    assert "does not look like a .tlog" in err and "no such file" in err and "--target-ned must be three" in err
    assert "Traceback" not in err
