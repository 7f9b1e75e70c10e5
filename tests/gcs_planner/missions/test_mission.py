"""Mission items: names and validity from pymavlink, NaN-aware equality, exact position scaling."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common

from gcs_planner.missions import Mission
from mavlink_mission.item import (
    command_name,
    decode_position,
    encode_position,
    format_position,
    frame_name,
    InvalidItemError,
    MissionItem,
    validate_item,
)


def test_names_come_from_the_mavlink_dialect() -> None:
    assert command_name(common.MAV_CMD_NAV_LOITER_TO_ALT) == "MAV_CMD_NAV_LOITER_TO_ALT"
    assert command_name(2000) == "MAV_CMD_IMAGE_START_CAPTURE"
    assert frame_name(3) == "MAV_FRAME_GLOBAL_RELATIVE_ALT"
    with pytest.raises(ValueError, match="unknown MAV_CMD 99999"):
        command_name(99999)
    with pytest.raises(ValueError, match="unknown MAV_FRAME 13"):
        frame_name(13)  # MAV_FRAME_RESERVED_13


def test_nan_parameters_compare_equal_and_hash_alike() -> None:
    a = MissionItem(seq=0, frame=3, command=16, param4=float("nan"), x=1, y=2, z=3.0)
    b = MissionItem(seq=0, frame=3, command=16, param4=math.nan, x=1, y=2, z=3.0)
    assert a == b and hash(a) == hash(b)
    assert a != MissionItem(seq=0, frame=3, command=16, param4=0.0, x=1, y=2, z=3.0)
    assert len({a, b}) == 1


@pytest.mark.parametrize(
    ("value", "frame", "encoded", "text"),
    [(-35.3632621, 3, -353632621, "-35.3632621"), (149.165237, 0, 1491652370, "149.1652370"),
     (-0.0000001, 3, -1, "-0.0000001"), (12.3456, 1, 123456, "12.3456"), (5.0, 2, 5, "5")],
)
def test_position_scaling_is_exact(value: float, frame: int, encoded: int, text: str) -> None:
    assert encode_position(value, frame) == encoded
    assert format_position(encoded, frame) == text
    assert encode_position(float(format_position(encoded, frame)), frame) == encoded
    assert decode_position(encoded, frame) == pytest.approx(value)


def test_position_refusals() -> None:
    with pytest.raises(ValueError, match="not an integer"):
        encode_position(0.5, 2)
    with pytest.raises(ValueError, match="int32"):
        encode_position(300.0, 0)
    with pytest.raises(ValueError, match="cannot be carried"):
        encode_position(math.nan, 3)


def test_validate_names_the_field() -> None:
    with pytest.raises(InvalidItemError) as info:
        validate_item(MissionItem(seq=0, frame=3, command=16, y=1_810_000_000))
    assert info.value.field == "y"
    with pytest.raises(InvalidItemError, match="mission_type"):
        validate_item(MissionItem(seq=0, frame=3, command=16, mission_type=7))


def test_mission_validate_checks_numbering_and_jumps() -> None:
    wp = MissionItem(seq=0, frame=3, command=16, x=1, y=1, z=10.0)
    jump = MissionItem(seq=1, frame=2, command=common.MAV_CMD_DO_JUMP, param1=0.0, param2=2.0)
    Mission(items=[wp, jump]).validate()
    with pytest.raises(InvalidItemError, match=r"items\[1\]: DO_JUMP target 5"):
        Mission(items=[wp, MissionItem(seq=1, frame=2, command=177, param1=5.0)]).validate()
    with pytest.raises(InvalidItemError, match=r"items\[0\]: seq 3, expected 0"):
        Mission(items=[MissionItem(seq=3, frame=3, command=16)]).validate()
    with pytest.raises(InvalidItemError, match="home: must have seq 0"):
        Mission(items=[wp], home=MissionItem(seq=4, frame=0, command=16)).validate()
    with pytest.raises(InvalidItemError, match=r"rally\[0\]: 0, expected 2"):
        Mission(rally=[MissionItem(seq=0, frame=3, command=5100)]).validate()


def test_source_is_not_compared() -> None:
    assert Mission(source="a.plan") == Mission(source="b.txt")


def test_items_of_one_shape_still_have_each_position_checked() -> None:
    """``validate`` checks the fields besides seq and position once for items that share them: each item's seq
    and position are still checked, and the first bad one is named."""
    first = MissionItem(seq=0, frame=3, command=16, x=10, y=10, z=50.0)
    twins = [first.with_fields(seq=k, x=10 + k) for k in range(5)]
    Mission(items=twins).validate()
    for field, bad in (("x", {"x": 910_000_000}), ("y", {"y": -1_810_000_000}), ("z", {"z": math.inf}),
                       ("z", {"z": math.nan})):
        items = list(twins)
        items[3] = items[3].with_fields(**bad)
        with pytest.raises(InvalidItemError, match=r"items\[3\]") as info:
            Mission(items=items).validate()
        assert info.value.field == field
    with pytest.raises(InvalidItemError, match=r"items\[2\]: seq 7, expected 2"):
        Mission(items=twins[:2] + [twins[2].with_fields(seq=7)]).validate()
