"""Errors of the ground-station MAVLink link, each with a one-line message the CLI can print as it is.

Every failure of a transfer is one of these; none of them is ever turned into a success. ``LinkError`` is the
base class, so a caller can catch everything the link raises with one ``except``.
"""
from __future__ import annotations

import enum

from gcs_planner.errors import WayfinderError


class VehicleHolds(enum.Enum):
    """What the vehicle holds after an upload failed once its MISSION_COUNT was sent, as a read-back found it.

    ``value`` is the sentence the error ends with; ``exit_code`` what ``gcs-planner`` exits with (documented in
    the README: 5 previous, 6 new but unverified, 7 neither, 8 unknown).
    """

    PREVIOUS = "vehicle still holds its previous mission"
    NEW_UNVERIFIED = "vehicle holds the NEW mission, but it could not be verified"
    NEITHER = "the vehicle now holds a mission that is neither: another ground station may be uploading"
    UNKNOWN = "unknown: link lost"

    @property
    def exit_code(self) -> int:
        return _EXIT_CODES[self]


_EXIT_CODES = {VehicleHolds.PREVIOUS: 5, VehicleHolds.NEW_UNVERIFIED: 6, VehicleHolds.NEITHER: 7,
               VehicleHolds.UNKNOWN: 8}


class LinkError(WayfinderError):
    """Base class of every error raised by :mod:`gcs_planner.link`.

    ``holds``: for a failure after MISSION_COUNT, what the vehicle was then found to hold (None before: nothing
    was sent); it is appended to the message and sets the exit code.
    """

    holds: VehicleHolds | None = None

    def noted(self, text: str) -> "LinkError":
        """This error with ``text`` appended to its message."""
        self.args = (f"{self.args[0] if self.args else type(self).__name__}; {text}",)
        return self

    def found(self, holds: VehicleHolds) -> "LinkError":
        """This error, with what the vehicle holds appended to its message and setting the exit code."""
        self.holds = holds
        self.exit_code = holds.exit_code
        return self.noted(holds.value)


class ConnectionFailed(LinkError):
    """The connection itself could not be opened (port in use, no such serial device, TCP refused ...)."""

    def __init__(self, url: str, cause: BaseException) -> None:
        self.url = url
        self.cause = cause
        super().__init__(f"cannot open {url}: {cause}")


class NoHeartbeat(LinkError):
    """No vehicle HEARTBEAT (ground stations and MAV_AUTOPILOT_INVALID senders ignored) arrived in time."""

    def __init__(self, url: str, timeout_s: float) -> None:
        self.url = url
        self.timeout_s = timeout_s
        super().__init__(f"no vehicle heartbeat on {url} within {timeout_s:.1f} s")


class LinkTimeout(LinkError):
    """The vehicle stopped answering: the expected message did not come after every retry."""

    def __init__(self, operation: str, waiting_for: str, attempts: int, timeout_s: float) -> None:
        self.operation = operation
        self.waiting_for = waiting_for
        self.attempts = attempts
        self.timeout_s = timeout_s
        super().__init__(
            f"{operation} failed: no {waiting_for} from the vehicle after {attempts} attempt(s) "
            f"of {timeout_s:.2f} s each"
        )


class MissionRejected(LinkError):
    """The vehicle answered with a MISSION_ACK carrying an error (a MAV_MISSION_RESULT other than ACCEPTED)."""

    def __init__(
        self,
        result_name: str,
        *,
        result: int,
        operation: str,
        description: str = "",
        seq: int | None = None,
        status_text: str | None = None,
    ) -> None:
        self.result_name = result_name
        self.result = result
        self.operation = operation
        self.description = description
        self.seq = seq
        self.status_text = status_text
        where = f" at item {seq}" if seq is not None else ""
        why = f" ({description})" if description else ""
        said = f"; vehicle said: {status_text!r}" if status_text else ""
        super().__init__(f"vehicle rejected the {operation}{where}: {result_name}{why}{said}")


class MissionProtocolError(LinkError):
    """The vehicle broke the mission protocol (e.g. requested an item beyond the count it was sent)."""


class CommandRejected(LinkError):
    """A COMMAND_LONG was answered with a COMMAND_ACK whose MAV_RESULT is not ACCEPTED."""

    def __init__(self, command_name: str, result_name: str, *, result: int, status_text: str | None = None) -> None:
        self.command_name = command_name
        self.result_name = result_name
        self.result = result
        self.status_text = status_text
        said = f"; vehicle said: {status_text!r}" if status_text else ""
        super().__init__(f"vehicle refused {command_name}: {result_name}{said}")


class VerificationFailed(LinkError):
    """The mission read back from the vehicle differs from the one uploaded."""

    def __init__(self, detail: str, *, seq: int | None = None, field: str | None = None,
                 sent: object = None, received: object = None) -> None:
        self.detail = detail
        self.seq = seq
        self.field = field
        self.sent = sent
        self.received = received
        super().__init__(f"read-back verification failed: {detail}")


class UploadDeadline(LinkError):
    """The whole upload (reading the old mission, sending, verifying) did not finish within its deadline."""

    def __init__(self, operation: str, done: int, total: int) -> None:
        self.operation = operation
        self.done = done
        self.total = total
        super().__init__(f"{operation} stopped at the upload's deadline ({done} of {total} items done)")


class InvalidMissionInput(LinkError):
    """The items handed to the uploader cannot be sent as they are (wrong seq order, wrong mission type ...)."""
