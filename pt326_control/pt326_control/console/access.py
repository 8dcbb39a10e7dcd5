"""Who may steer the bench: loopback binding, the token, the page's origin. Plain Python.

Bound to a loopback address (the default, 127.0.0.1) only this machine's users reach the
console and no token is asked. Bound to any other address (0.0.0.0, a lab network) every
control needs the token printed at start, sent as ``Authorization: Bearer <token>``.
Whatever the address, a control from a page of another origin is refused (a web page in the
operator's browser must not steer the bench), and on loopback the ``Host`` header must name
this machine (no DNS rebinding).
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from urllib.parse import urlsplit

LOOPBACK_NAMES = {"localhost", "ip6-localhost", "ip6-loopback"}


def is_loopback(host: str) -> bool:
    host = host.strip("[]").lower()
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything, so treat it as open


def new_token() -> str:
    return secrets.token_urlsafe(18)


class AccessPolicy:
    def __init__(self, host: str, token: str | None = None) -> None:
        self.host = host
        self.loopback = is_loopback(host)
        self.token_required = not self.loopback
        if self.token_required and not token:
            token = new_token()
        if token is not None and (len(token) < 8 or not token.isprintable() or " " in token):
            raise ValueError("a console token needs at least 8 printable characters, no spaces")
        self.token = token

    def token_ok(self, authorization: str | None) -> bool:
        """The ``Authorization`` header carries the token (always True when none is needed)."""
        if not self.token_required:
            return True
        if not authorization or not authorization.startswith("Bearer "):
            return False
        given = authorization[len("Bearer "):].strip()
        return hmac.compare_digest(given.encode(), self.token.encode())

    def origin_ok(self, origin: str | None, host_header: str | None) -> bool:
        """A browser's ``Origin`` must be this console's own (no cross-site controls)."""
        if origin is None:
            return True  # not sent by a page (curl, a script): the token rules apply
        return bool(host_header) and urlsplit(origin).netloc.lower() == host_header.lower()

    def host_ok(self, host_header: str | None) -> bool:
        """On loopback the ``Host`` must be a loopback name or address (DNS rebinding)."""
        if not self.loopback:
            return True
        if not host_header:
            return False
        name = urlsplit("//" + host_header).hostname or ""
        return is_loopback(name)
