"""Loopback ports for tests: the one free-port helper (the product itself lets the system pick ports)."""
import socket


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A loopback port nobody is bound to right now (UDP by default)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
