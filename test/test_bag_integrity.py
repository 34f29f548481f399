"""Bag integrity: real CRCs in our mcap files, checked on read; bad truth messages in ``track``.

The flip study (``test/helpers/bag_flips.py``) flips real bytes in copies of a sample bag:
before the CRCs, ``bag info`` noticed none of 20 flips in the chunks and ``bag track`` ran on
with changed estimates for 3 of them; now ``info --verify`` and ``track`` refuse every one with
a line that names the file and the chunk.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.bag_flips import run_study

from ppf_tma.bag import mcap_crc, mcap_layout
from ppf_tma.bag.errors import BagError
from ppf_tma.bag.reader import BagReader, read_raw
from ppf_tma.bag.writer import BagWriter
from ppf_tma.cli import main

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "bags" / "paper_gaussian"
CHUNK_NAME = r"chunk [12] of 2 \(offset \d+, /bearing, /clock, /ownship/odom, /target/truth; "


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def test_flipped_bytes_in_chunks_are_all_detected_and_named() -> None:
    study = run_study(SAMPLE, flips=20, seed=0, region="chunks")
    assert study.counts["info --verify"]["detected"] == 20, study.table()
    assert study.counts["track"]["detected"] == 20, study.table()
    for _, _, outcomes in study.cases:
        for name in ("info --verify", "track"):
            line = outcomes[name].message
            assert line.startswith(f"ppf-tma bag {name.split()[0]}: error: "), line
            assert "paper_gaussian.mcap: corrupt bag: " in line, line
            assert re.search(CHUNK_NAME, line), line


@pytest.mark.parametrize("region", ["indexes", "summary"])
def test_flips_in_message_indexes_and_summary_are_detected(region: str) -> None:
    study = run_study(SAMPLE, flips=8, seed=1, region=region)
    assert study.counts["info --verify"]["detected"] == 8, study.table()
    assert study.counts["track"]["detected"] == 8, study.table()
    if region == "summary":  # plain info reads the summary, and checks its CRC
        assert study.counts["info"]["detected"] == 8, study.table()


def test_sample_bags_carry_every_crc_and_the_mcap_library_accepts_them() -> None:
    from mcap.reader import make_reader

    for bag in sorted(p.parent for p in (REPO / "bags").glob("*/metadata.yaml")):
        verified = mcap_crc.verify(_mcap(bag))
        assert verified.complete, (bag, verified)
        with _mcap(bag).open("rb") as f:  # validates the chunk and data section CRCs
            count = sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())
        assert count == sum(len(m) for m in read_raw(bag).values())


def _crc_fields(data: bytes) -> list[int]:
    """Offsets of every CRC field of an mcap file (chunks, DataEnd, footer)."""
    layout = mcap_layout.parse(Path("x.mcap"), data)
    mcap_layout.walk_data(layout)
    fields = [mcap_layout.read_chunk(layout, r).crc_offset for r in layout.chunks]
    assert layout.data_end is not None
    return [*fields, layout.data_end.body, layout.footer + mcap_layout.PREFIX + 16]


def test_seal_writes_only_the_crc_fields(tmp_path: Path) -> None:
    sealed = _mcap(SAMPLE).read_bytes()
    unsealed = bytearray(sealed)
    for offset in _crc_fields(sealed):
        struct.pack_into("<I", unsealed, offset, 0)
    path = tmp_path / "x.mcap"
    path.write_bytes(bytes(unsealed))
    before = mcap_crc.verify(path)
    assert not before.complete and before.chunks_with_crc == 0
    assert "partly unverifiable" in before.describe()
    assert mcap_crc.seal(path) == 2
    assert path.read_bytes() == sealed


def test_a_wrong_stored_chunk_crc_is_found_by_the_mcap_library(tmp_path: Path) -> None:
    """Data intact, CRC field changed: only a CRC check can tell (the library's, per chunk)."""
    from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

    data = bytearray(_mcap(SAMPLE).read_bytes())
    offset = _crc_fields(bytes(data))[1]  # chunk 2's uncompressed_crc
    (sealed,) = struct.unpack_from("<I", data, offset)
    struct.pack_into("<I", data, offset, sealed ^ 0x5A5A5A5A)
    path = tmp_path / "x.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(BagError) as err:
        mcap_crc.verify(path)
    assert re.search(
        r"chunk 2 of 2 \(offset \d+, .*\) is damaged: CRC mismatch \(stored "
        f"{sealed ^ 0x5A5A5A5A:#010x}, computed {sealed:#010x}\\)$",
        str(err.value),
    ), str(err.value)
    layout = mcap_layout.parse(path, bytes(data))
    mcap_layout.walk_data(layout)
    chunk = mcap_crc._library_chunk(layout, layout.chunks[1])
    with pytest.raises(CRCValidationError):  # what verify() turned into that line
        get_chunk_data_stream(chunk, validate_crc=True)
    assert mcap_crc.verify(path, full=False).summary_crc  # the summary does not cover chunks


def test_every_written_bag_is_sealed(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    assert main(["bag", "record-sim", "--out", str(out), "--no-clock"]) == 0
    assert mcap_crc.verify(_mcap(out)).complete
    with BagWriter(tmp_path / "empty") as writer:
        writer.add_topic("/bearing", "ppf_tma_msgs/msg/Bearing")
    assert mcap_crc.verify(_mcap(tmp_path / "empty")).complete


def test_unsealed_bag_verifies_with_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "old"
    shutil.copytree(SAMPLE, bag)
    data = bytearray(_mcap(bag).read_bytes())
    for offset in _crc_fields(bytes(data)):
        struct.pack_into("<I", data, offset, 0)
    _mcap(bag).write_bytes(bytes(data))
    assert main(["bag", "info", "--verify", str(bag)]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line == (
        "Integrity:         paper_gaussian.mcap: ok, partly unverifiable (written "
        "without CRCs): 0 of 2 chunk CRCs, no data section CRC, no summary CRC"
    )


def test_info_verify_on_a_good_bag(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "info", "--verify", str(SAMPLE)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == (
        "Integrity:         paper_gaussian.mcap: ok: 2 of 2 chunk CRCs, data section CRC, "
        "summary CRC"
    )


def test_sqlite3_verify_runs_the_integrity_check(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "db"
    assert (
        main(["bag", "record-sim", "--out", str(bag), "--storage", "sqlite3", "--no-clock"]) == 0
    )
    capsys.readouterr()
    assert main(["bag", "info", "--verify", str(bag)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == (
        "Integrity:         db.db3: ok: PRAGMA integrity_check (B-tree structure only: message "
        "bytes carry no checksum in sqlite3)"
    )
    db = bag / "db.db3"
    data = bytearray(db.read_bytes())
    page = struct.unpack_from(">H", data, 16)[0]
    data[2 * page] = 0xFF  # page 3's b-tree page type byte
    db.write_bytes(bytes(data))
    assert main(["bag", "info", "--verify", str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{db}: corrupt bag: sqlite3 integrity check failed" in err[0], err


def test_track_names_the_chunk_in_one_line_without_traceback(tmp_path: Path) -> None:
    bag = tmp_path / "flipped"
    shutil.copytree(SAMPLE, bag)
    data = bytearray(_mcap(bag).read_bytes())
    data[100_000] ^= 0x10  # inside chunk 2
    _mcap(bag).write_bytes(bytes(data))
    proc = subprocess.run(
        [sys.executable, "-m", "ppf_tma.cli", "bag", "track", str(bag), "--particles", "50"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    layout = mcap_layout.parse(Path("x.mcap"), _mcap(SAMPLE).read_bytes())
    mcap_layout.walk_data(layout)
    offset = layout.chunks[1].offset  # chunk 2 of the sample bag
    assert lines[0].startswith(
        f"ppf-tma bag track: error: {_mcap(bag)}: corrupt bag: chunk 2 of 2 (offset {offset}, "
        "/bearing, /clock, /ownship/odom, /target/truth; bag time "
        "1000001287.000000000-1000001920.000000000) is damaged: "
    ), lines[0]
    assert proc.stdout == ""  # nothing was tracked


# -- bad truth messages ----------------------------------------------------------------------


def _bag_with_bad_truth(tmp_path: Path) -> Path:
    """The sample bag with the truth at scan 10 given a zero quaternion and at scan 20 a NaN x."""
    out = tmp_path / "bad_truth"
    with BagReader(SAMPLE) as src, BagWriter(out) as dst:
        topics = src.topics()
        for info in topics.values():
            dst.add_topic(info.name, info.msgtype, info.qos)
        k = 0
        for topic, stamp, msg in src.messages():
            if topic == "/target/truth":
                k += 1
                pose = msg.pose.pose  # type: ignore[attr-defined]
                if k == 10:
                    q = pose.orientation
                    q.x = q.y = q.z = q.w = 0.0
                if k == 20:
                    pose.position.x = math.nan
            dst.write_message(topic, stamp, msg)
    return out


def test_bad_truth_messages_are_skipped_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _bag_with_bad_truth(tmp_path)
    out_json = tmp_path / "t.json"
    code = main(
        [
            "bag",
            "track",
            str(bag),
            "--particles",
            "300",
            "--quiet",
            "--json",
            str(out_json),
            "--csv",
            str(tmp_path / "t.csv"),
        ]
    )
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert cap.err.strip().splitlines() == [
        "warning: skipping the /target/truth message stamped 1000000360.000000000: orientation "
        "must be a finite non-zero quaternion, got (0.0, 0.0, 0.0, 0.0)",
        "warning: skipping the /target/truth message stamped 1000000760.000000000: state x "
        "must be finite, got nan",
    ]
    assert "(dropped: bad truth 2)" in cap.out
    data = json.loads(out_json.read_text(), parse_constant=lambda c: pytest.fail(c))
    errors = [e["error_m"] for e in data["estimates"]]
    assert len(errors) == 49 and all(e is not None and math.isfinite(e) for e in errors)
    assert "nan" not in (tmp_path / "t.csv").read_text().lower()


def test_json_writes_null_for_every_non_finite_number(tmp_path: Path) -> None:
    from ppf_tma.bag import report
    from ppf_tma.bag.offline import OfflineRun, Scan, run_tracker, tracker_settings_from

    config, _ = tracker_settings_from(None, "ppf", 100, 0)
    result: OfflineRun = run_tracker(SAMPLE, config, log=lambda _: None)
    scan = result.scans[-1]
    result.scans[-1] = Scan(scan.output, (math.nan, math.inf, -math.inf, 0.0))
    path = tmp_path / "nan.json"
    report.write_json(result, path, SAMPLE)
    data = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(c))
    last = data["estimates"][-1]
    assert (last["true_x_m"], last["true_vx_mps"], last["true_y_m"]) == (None, None, None)
    assert last["true_vy_mps"] == 0.0 and last["error_m"] is None
    assert data["summary"]["rms_error_m"] is None
