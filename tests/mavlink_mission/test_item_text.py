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


def test_float32_is_numpys_round_to_nearest_cast_overflow_included():
    import numpy as np

    from mavlink_mission.item import float32

    rng = np.random.default_rng(7)
    biggest = float(np.finfo(np.float32).max)
    halfway = biggest * (1 + 2.0 ** -25)  # rounds to FLT_MAX below the midpoint, to an infinity from it
    values = [0.0, -0.0, 1e-46, -1e-46, 1.4e-45, 42.23, biggest, np.nextafter(halfway, 0.0), halfway, 1e39, -1e39,
              math.inf, -math.inf] + list(rng.uniform(-1e6, 1e6, 2000)) + list(rng.lognormal(0, 60, 2000) *
                                                                          rng.choice([-1, 1], 2000))
    with np.errstate(over="ignore"):
        expected = [float(np.float32(v)) for v in values]
    got = [float32(v) for v in values]
    assert [(g, math.copysign(1, g)) for g in got] == [(e, math.copysign(1, e)) for e in expected]
    assert math.isnan(float32(math.nan))


def test_with_fields_is_dataclasses_replace():
    from dataclasses import replace

    item = MissionItem(seq=3, frame=6, command=16, param1=1.5, param4=math.nan, x=10, y=-20, z=42.0)
    for changes in ({}, {"seq": 4}, {"param2": 2.5, "x": 11, "frame": 3}, {"z": math.nan, "current": 1}):
        copy = item.with_fields(**changes)
        assert copy == replace(item, **changes) and copy is not item and type(copy) is MissionItem
        assert hash(copy) == hash(replace(item, **changes))
    assert item == MissionItem(seq=3, frame=6, command=16, param1=1.5, param4=math.nan, x=10, y=-20, z=42.0)
    import pytest

    with pytest.raises(TypeError, match="no field lat"):
        item.with_fields(lat=1)
