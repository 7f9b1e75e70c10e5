"""The ground station's one exception hierarchy: every user's mistake and every vehicle's refusal.

``WayfinderError`` is the base; the CLI catches it (and only it) and prints its message as one line. Any
other exception is a bug, and keeps its traceback. The subclasses live beside what raises them:

- ``gcs_planner.missions.MissionFileError``: a mission file that cannot be read or written unchanged;
- ``gcs_planner.planning.PlanningError``: a mission that cannot be planned as it is;
- ``gcs_planner.link.LinkError`` and its subclasses: a link that fails or a vehicle that refuses;
- ``gcs_planner.viewer.ViewerError``: a viewer that cannot be opened as asked;
- ``gcs_planner.cli.CliError``: a command line that asks for something impossible.
"""
from __future__ import annotations


class WayfinderError(Exception):
    """Base of every error the ground station reports to its user (one line, no traceback).

    ``exit_code``: what ``gcs-planner`` exits with (1 unless the error says more, see
    ``gcs_planner.link.errors.VehicleHolds``)."""

    exit_code: int = 1
