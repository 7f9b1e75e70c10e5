"""Fixtures for sitl_bridge tests."""
import pytest

from sitl_support import free_port
from sitl_bridge.vehicle import open_link


@pytest.fixture
def gcs_udp():
    """A ground-station UDP listener on a free loopback port: (port, connection)."""
    port = free_port()
    conn = open_link(f"udpin:127.0.0.1:{port}", 255, 190, None)
    yield port, conn
    conn.close()
