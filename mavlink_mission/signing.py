"""MAVLink 2 signing keys: reading a key file, and setting a pymavlink connection up to require signatures."""
from __future__ import annotations

import hashlib
from pathlib import Path


class SigningKeyError(ValueError):
    """The signing key file is missing, unreadable or empty."""


def key_from_text(data: bytes) -> bytes:
    """The 32-byte secret key a key file's content means.

    64 hexadecimal digits are the key itself; exactly 32 other bytes are taken raw; anything else is a
    passphrase whose SHA-256 is the key (as MAVProxy's ``signing setup PASSPHRASE`` does).
    """
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(data) == 32:
        return bytes(data)
    if not text:
        raise SigningKeyError("signing key file is empty")
    return hashlib.sha256(text).digest()


def load_signing_key(path: str | Path) -> bytes:
    """Read a signing key file (see ``key_from_text``); SigningKeyError with a one-line reason on failure."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"cannot read signing key file {path}: {exc.strerror or exc}") from None
    return key_from_text(data)


def require_signing(connection, key: bytes) -> None:
    """Make ``connection`` (a pymavlink mavfile) sign what it sends and accept only messages signed with ``key``.

    No unsigned message is let through (pymavlink turns rejected frames into BAD_DATA).
    """
    connection.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)
