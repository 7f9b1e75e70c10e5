"""Float MAVLink parameters as files show them: the shortest decimal of the float32 they travel as."""
import math
import struct

import pytest

from mavlink_mission.item import MissionItem, param_for_file, same_on_wire


def f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


@pytest.mark.parametrize("value, shown", [(f32(42.23), 42.23), (f32(0.1), 0.1), (f32(123456.789), 123456.79),
                                          (33.5, 33.5), (-1.0, -1.0), (0.1, 0.1), (42.123456789012, 42.123456789012)])
def test_a_float32_is_written_as_its_shortest_decimal_and_a_double_as_it_is(value, shown):
    assert param_for_file(value) == shown
    assert f32(param_for_file(value)) == f32(value)  # the vehicle stores the same float32


def test_nan_and_infinities_stay():
    assert math.isnan(param_for_file(math.nan)) and param_for_file(math.inf) == math.inf


def test_items_that_send_the_same_message_are_the_same_on_the_wire():
    a = MissionItem(seq=1, frame=3, command=16, x=1, y=2, z=f32(42.23), param4=math.nan)
    assert same_on_wire(a, MissionItem(seq=1, frame=3, command=16, x=1, y=2, z=42.23, param4=math.nan))
    assert not same_on_wire(a, MissionItem(seq=1, frame=3, command=16, x=1, y=2, z=42.24, param4=math.nan))
    assert not same_on_wire(a, MissionItem(seq=1, frame=3, command=16, x=1, y=3, z=42.23, param4=math.nan))
    assert not same_on_wire(a, MissionItem(seq=1, frame=3, command=16, x=1, y=2, z=42.23, param4=0.0))


def test_equality_sees_every_field():
    """MissionItem compares its fields by name: a field added later and left out of the comparison fails here."""
    import dataclasses

    base = MissionItem(seq=1, frame=3, command=16)
    for f in dataclasses.fields(MissionItem):
        value = getattr(base, f.name)
        changed = dataclasses.replace(base, **{f.name: value + 1})
        assert changed != base, f.name
    assert MissionItem(seq=1, frame=3, command=16, z=math.nan) == MissionItem(seq=1, frame=3, command=16, z=math.nan)
