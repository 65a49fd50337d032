"""The DBC, the E2E protection and the frame-bit count."""

from __future__ import annotations

import can
import cantools
import pytest
from cantools.autosar.end_to_end import check_profile2_crc, compute_profile2_crc
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.busload import crc15, frame_bits, stuff_count
from hil.frames import DIAG, FEEDBACK, SETPOINT, SLOSH, SWING, SYNC, Check, Codec, dbc_path

DB = cantools.database.load_file(str(dbc_path()))   # plain cantools, as any DBC tool reads it
DATA_IDS = {m.name: [int(x) for x in m.dbc.attributes["E2EDataIDs"].value.split(",")]
            for m in DB.messages}


def _value(sig: cantools.database.can.Signal) -> st.SearchStrategy[float]:
    lo, hi = int(sig.minimum / sig.scale), int(sig.maximum / sig.scale)
    return st.integers(lo, hi).map(lambda r: r * sig.scale if sig.scale != 1 else r)


def _payload_signals(name: str) -> list[cantools.database.can.Signal]:
    return [s for s in DB.get_message_by_name(name).signals if s.name not in ("CRC", "Counter")]


@pytest.mark.parametrize("name", [m.name for m in DB.messages])
@settings(max_examples=40, deadline=None)
@given(data=st.data(), n_before=st.integers(0, 40))
def test_every_frame_decodes_to_the_values_sent(name: str, data: st.DataObject,
                                                n_before: int) -> None:
    sigs = _payload_signals(name)
    values = {s.name: data.draw(_value(s), label=s.name) for s in sigs}
    tx = Codec()
    for _ in range(n_before):
        tx.encode(name, **values)
    frame = tx.encode(name, **values)
    msg = DB.get_message_by_frame_id(frame.arbitration_id)
    dec = msg.decode(frame.data, decode_choices=False)
    for s in sigs:
        assert dec[s.name] == pytest.approx(values[s.name], abs=s.scale / 2), s.name
    assert dec["Counter"] == n_before % 16
    # the library's profile-2 CRC with the DBC's data ID for this counter
    data_id = DATA_IDS[name][dec["Counter"]]
    assert dec["CRC"] == compute_profile2_crc(bytes(frame.data), data_id)


@pytest.mark.parametrize("name", [m.name for m in DB.messages])
def test_e2e_check_fails_on_every_single_flipped_bit(name: str) -> None:
    tx, rx = Codec(), Codec()
    sigs = _payload_signals(name)
    frame = tx.encode(name, **{s.name: s.maximum / 3 for s in sigs})
    msg = rx.message(name)
    assert check_profile2_crc(bytes(frame.data), msg)
    for bit in range(8 * len(frame.data)):
        bad = bytearray(frame.data)
        bad[bit // 8] ^= 1 << (bit % 8)
        assert not check_profile2_crc(bytes(bad), msg), bit
        rx.reset_rx()
        got = rx.decode(can.Message(arbitration_id=frame.arbitration_id, data=bytes(bad),
                                    is_extended_id=False))
        assert got is not None and got.check == Check.CRC


def test_counter_sequence_lost_replayed_and_length() -> None:
    tx, rx = Codec(), Codec()
    frames = [tx.encode(SETPOINT, ControlWord=15, TargetPosition=k) for k in range(6)]
    assert rx.decode(frames[0]).ok and rx.decode(frames[1]).ok
    assert rx.decode(frames[1]).check == Check.REPLAYED          # repeated
    lost = rx.decode(frames[4])                                    # 2 and 3 never came
    assert lost.check == Check.LOST and lost.lost == 2
    assert rx.decode(frames[2]).check == Check.REPLAYED           # an old frame replayed
    assert rx.decode(frames[5]).ok
    short = can.Message(arbitration_id=frames[0].arbitration_id, data=frames[0].data[:7],
                        is_extended_id=False)
    assert rx.decode(short).check == Check.LENGTH


def test_node_ids_shift_like_canopen_cob_ids() -> None:
    c1, c5 = Codec(1), Codec(5)
    assert c1.frame_id(SETPOINT) == 0x201 and c5.frame_id(SETPOINT) == 0x205
    assert c5.frame_id(FEEDBACK) == 0x185 and c5.frame_id(SYNC) == 0x080 == c1.frame_id(SYNC)
    assert c1.decode(c5.encode(SWING, Cycle=1, SwingAngle=0.1)) is None   # not node 1's


def test_sensor_values_saturate_and_keep_1e_9_resolution() -> None:
    tx, rx = Codec(), Codec()
    v = 0.123456789123
    got = rx.decode(tx.encode(SWING, Cycle=7, SwingAngle=v)).values["SwingAngle"]
    assert abs(got - v) <= 0.5e-9
    got = rx.decode(tx.encode(SLOSH, FollowingError=10**6, WallElevation=9.0)).values
    assert got["FollowingError"] == 32767 and got["WallElevation"] == pytest.approx(2.147483647)
    assert rx.decode(tx.encode(DIAG, Rejected=3, Lost=2, FaultReason=7, FaultCycle=9)).ok


def _stuff_reference(bits: str) -> int:
    count, run, last = 0, 0, ""
    for b in bits:
        run = run + 1 if b == last else 1
        last = b
        if run == 5:
            count += 1
            last, run = ("1" if b == "0" else "0"), 1
    return count


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="01", min_size=1, max_size=140))
def test_stuff_count_matches_bit_by_bit_stuffing(bits: str) -> None:
    assert stuff_count(bits) == _stuff_reference(bits)


def _crc15_reference(bits: str) -> int:
    crc = 0
    for b in bits:
        nxt = int(b) ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="01", min_size=1, max_size=140))
def test_crc15_matches_the_bitwise_definition(bits: str) -> None:
    assert crc15(bits) == _crc15_reference(bits)


def test_frame_bits_known_frames() -> None:
    # all-zero standard frame, ID 0, DLC 8: SOF, ID, RTR, IDE, r0 (15 zeros), DLC 1000,
    # 64 data zeros, its CRC-15, then the 13-bit tail (delimiters, ACK, EOF, intermission)
    zero = can.Message(arbitration_id=0, data=bytes(8), is_extended_id=False)
    body = "0" * 15 + "1000" + "0" * 64
    stuffed = body + format(_crc15_reference(body), "015b")
    assert frame_bits(zero) == len(stuffed) + _stuff_reference(stuffed) + 13
    # an 8-byte frame never exceeds the classic worst case 8n + 44 + floor((34 + 8n - 1)/4) + 3
    for data in (bytes(8), b"\xff" * 8, bytes(range(8))):
        m = can.Message(arbitration_id=0x201, data=data, is_extended_id=False)
        assert 111 <= frame_bits(m) <= 64 + 44 + (34 + 64 - 1) // 4 + 3
