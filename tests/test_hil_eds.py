"""The virtual drive's EDS: canopen reads it, and it holds every object the bridge uses."""

from __future__ import annotations

import re
from pathlib import Path

import canopen
import pytest
from canopen.objectdictionary import ODVariable

from msic.errors import BusError
from msic_hil.protocol import od as O

CIA301 = (0x1000, 0x1001, 0x1003, 0x1005, 0x1006, 0x1014, 0x1017, 0x1018,
          *range(0x1400, 0x1404), *range(0x1600, 0x1604), *range(0x1800, 0x1804),
          *range(0x1A00, 0x1A04))
CIA402 = (0x603F, 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x6065, 0x606C, 0x607A,
          0x6085, 0x60B1, 0x60C2, 0x60F4, 0x6502)


def _var(od: canopen.ObjectDictionary, index: int, sub: int = 0) -> ODVariable:
    obj = od[index]
    return obj if isinstance(obj, ODVariable) else obj[sub]


def test_the_eds_loads_with_canopen_and_has_the_drive_objects() -> None:
    od = canopen.import_od(str(O.eds_path()), 5)
    for index in (*CIA301, *CIA402, *O.BRIDGE_OBJECTS, *O.SENSOR_OBJECTS, *O.OPTIONAL_OBJECTS):
        assert index in od, f"0x{index:04X}"
    assert _var(od, 0x1000).default == O.DEVICE_TYPE_SERVO           # CiA 402 servo drive
    assert _var(od, 0x6502).default & O.SUPPORTED_CSP
    assert _var(od, 0x1400, 1).default == 0x205 and _var(od, 0x1800, 1).default == 0x185
    assert _var(od, 0x1014).default == 0x85                           # $NODEID resolved
    assert od.device_information.product_number == _var(od, 0x1018, 2).default


def test_every_object_the_bridge_maps_is_mappable_the_right_way() -> None:
    od = O.load_od(1)
    for index in (O.CONTROLWORD, O.TARGET_POSITION, O.VELOCITY_OFFSET):    # RPDOs
        v = _var(od, index)
        assert v.pdo_mappable and v.writable, hex(index)
    for index in (O.STATUSWORD, O.POSITION_ACTUAL, *O.SENSOR_OBJECTS):     # TPDOs
        v = _var(od, index)
        assert v.pdo_mappable and v.readable, hex(index)
    # the sensors travel as REAL64: full resolution for the 1e-9 residual comparison
    assert all(_var(od, i).data_type == canopen.objectdictionary.REAL64
               for i in (O.SWING_ANGLE, O.WALL_ELEVATION))
    # the drive's limits are its own: read-only
    for index in (O.ACCEL_LIMIT, O.VELOCITY_LIMIT, O.WATCHDOG_CYCLES):
        assert not _var(od, index).writable


def test_an_eds_missing_an_object_the_bridge_needs_names_it(tmp_path: Path) -> None:
    text = O.eds_path().read_text()
    for index in (0x60C2, 0x1018, 0x6041):
        cut = re.sub(rf"\[{index:04X}(sub\d+)?\][^\[]*", "", text)
        cut = re.sub(rf"^\d+=0x{index:04X}\r?\n", "", cut, flags=re.M)
        path = tmp_path / f"no_{index:04X}.eds"
        path.write_text(cut)
        od = O.load_od(1, path)
        assert index not in od
        with pytest.raises(BusError, match=f"0x{index:04X}"):
            O.check_objects(od)
    with pytest.raises(BusError, match="eds="):
        O.load_od(1, tmp_path / "absent.eds")


@pytest.mark.parametrize("rate,want", [(1000, (1, -3)), (100, (1, -2)), (250, (4, -3)),
                                       (10000, (1, -4)), (2000, (5, -4))])
def test_interpolation_period_is_exact(rate: float, want: tuple[int, int]) -> None:
    v, i = O.interpolation_period(rate)
    assert (v, i) == want and abs(O.period_of(v, i) - 1 / rate) < 1e-15


def test_a_rate_0x60c2_cannot_express_is_refused() -> None:
    with pytest.raises(BusError, match="rate=3000"):
        O.interpolation_period(3000)


def test_every_object_a_bridge_run_touches_is_in_the_eds() -> None:
    """Read off the bus: the index of every SDO request and every mapped entry written."""
    import can

    from msic_hil.master.commission.options import BridgeOptions
    from msic_hil.run.testing import fast, move_table, run_embedded

    class Frames(can.Listener):
        def __init__(self) -> None:
            self.frames: list[can.Message] = []

        def on_message_received(self, msg: can.Message) -> None:
            self.frames.append(msg)

    log = Frames()
    s = run_embedded(move_table(0.05), options=fast(BridgeOptions(settle_s=0.05)),
                     logger=log).summary
    assert s.stop_reason is None
    od = O.load_od(1)
    touched, mapped = set(), set()
    for f in log.frames:
        d = bytes(f.data)
        if f.arbitration_id == 0x601 and d[0] & 0xE0 in (0x20, 0x40):    # initiate down/up
            index, sub = int.from_bytes(d[1:3], "little"), d[3]
            touched.add((index, sub))
            if d[0] & 0xE0 == 0x20 and (0x1600 <= index < 0x1800 or 0x1A00 <= index < 0x1C00) \
                    and sub:
                entry = int.from_bytes(d[4:8], "little")
                if entry:
                    mapped.add((entry >> 16, (entry >> 8) & 0xFF))
    assert len(touched) > 40
    for index, sub in touched | mapped:
        assert index in od, f"0x{index:04X}"
        obj = od[index]
        assert isinstance(obj, ODVariable) or sub in obj, f"0x{index:04X}.{sub}"
    assert {(0x6040, 0), (0x607A, 0), (0x6041, 0), (0x6064, 0), (0x2000, 0), (0x2001, 0),
            (0x2002, 0)} <= mapped


def test_the_eds_states_the_stop_deceleration_range_and_bound_of_the_default_drive() -> None:
    """0x6085's limits are the drive's [minimum stop deceleration, a_max], not 1..2^32-1;
    a drive configured otherwise serves its own range (and its figures in 0x2013 / 0x2014)."""
    from msic_hil.drive.axis import DriveConfig
    from msic_hil.drive.node import CanopenDrive
    from msic_hil.run.testing import default_plant

    od = O.load_od(1)
    qs = _var(od, O.QUICK_STOP_DECEL)
    drive = CanopenDrive(DriveConfig(), default_plant())
    assert (qs.min, qs.max) == (drive.cfg.stop_decel_min_counts, drive.cfg.a_max_counts)
    for index in (O.STOP_DECEL_MIN, O.STOP_TIME_BOUND):
        var = _var(od, index)
        assert not var.writable and var.default == drive.value(index), f"0x{index:04X}"
    other = CanopenDrive(DriveConfig(a_max=2.0, stop_decel_min=0.2), default_plant())
    served = _var(other.od, O.QUICK_STOP_DECEL)
    assert (served.min, served.max) == (200_000, 2_000_000)
    assert other.value(O.QUICK_STOP_DECEL) == 2_000_000 and other.value(O.STOP_DECEL_MIN) == 200_000
