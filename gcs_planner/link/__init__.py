"""The ground-station side of the MAVLink mission and command protocols.

    with connect("udpin:127.0.0.1:14550") as link:    # waits for the vehicle's HEARTBEAT
        link.upload_and_verify(items)                  # a success only once the read-back matches
"""
from gcs_planner.link.errors import (
    CommandRejected,
    ConnectionFailed,
    InvalidMissionInput,
    LinkError,
    LinkTimeout,
    MissionProtocolError,
    MissionRejected,
    NoHeartbeat,
    UploadDeadline,
    VehicleHolds,
    VerificationFailed,
)
from gcs_planner.link.vehicle_link import (
    ACK_TIMEOUT_S,
    ITEM_TIMEOUT_S,
    MAX_RETRIES,
    DownloadedMission,
    ItemDifference,
    UploadReport,
    VehicleInfo,
    VehicleLink,
    VerifiedUpload,
    auto_mode_params,
    connect,
    first_difference,
    from_wire_items,
    mission_result_name,
    to_wire_items,
    vehicle_holds,
)
from gcs_planner.link.verification import FIELD_RULES

__all__ = ["FIELD_RULES", "ACK_TIMEOUT_S", "CommandRejected", "ConnectionFailed", "DownloadedMission", "ITEM_TIMEOUT_S",
           "InvalidMissionInput", "ItemDifference", "LinkError", "LinkTimeout", "MAX_RETRIES", "MissionProtocolError",
           "MissionRejected", "NoHeartbeat", "UploadDeadline", "UploadReport", "VehicleHolds", "VehicleInfo", "VehicleLink", "VerificationFailed",
           "VerifiedUpload", "auto_mode_params", "connect", "first_difference", "from_wire_items",
           "mission_result_name", "to_wire_items", "vehicle_holds"]
