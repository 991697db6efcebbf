"""The mission's MAVLink dialect (mission-computer/dialect/emitters.xml) read by pymavlink:
the module mavgen generates from the same XML the Rust side generates its types from
(mavlink-bindgen) decodes an EMITTER_REPORT frame of a firmware-sim tlog, and its id and
CRC-extra byte are the ones the Rust code uses (59500 and 130, pinned by
mission-computer's dialect test)."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))
import emitter_dialect  # noqa: E402

FIRMWARE_SIM = ROOT / "target" / "release" / "firmware-sim"


def test_the_generated_dialect_has_the_report_with_the_rust_sides_id_and_crc_extra(tmp_path):
    m = emitter_dialect.load(str(tmp_path))
    assert m.MAVLINK_MSG_ID_EMITTER_REPORT == 59500
    assert m.MAVLink_emitter_report_message.crc_extra == 130
    assert m.MAVLINK_MSG_ID_HEARTBEAT == 0  # the common set is included


@pytest.mark.skipif(not FIRMWARE_SIM.exists(), reason="build firmware-sim first (cargo build --release -p firmware-sim)")
def test_a_popup_tlogs_emitter_reports_decode(tmp_path):
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    emitter_dialect.load(str(tmp_path / "dialect"))
    tlog = tmp_path / "popup.tlog"
    subprocess.run([str(FIRMWARE_SIM), "run", "--scenario", "popup-4", "--transport", "memory",
                    "--tlog", str(tlog)], check=True, capture_output=True)
    conn = mavutil.mavlink_connection(str(tlog), dialect="emitters")
    reports, bad = [], 0
    while (msg := conn.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            bad += 1
        elif msg.get_type() == "EMITTER_REPORT":
            reports.append(msg)
    assert bad == 0
    assert reports, "a pop-up mission reports its pop-ups"
    for r in reports:
        assert (r.get_srcSystem(), r.get_srcComponent()) in {(1, 1), (2, 1)}
        assert r.state == 0 and r.radius > 0 and r.position_error >= 0
        assert (r.kind == 1) == (r.emitter_id == 0)
