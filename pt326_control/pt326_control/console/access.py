"""Who may steer the bench: loopback binding, the token, the page's origin. Plain Python.

Bound to a loopback address (the default, 127.0.0.1) only this machine's users reach the
console and no token is asked. Bound to any other address (0.0.0.0, a lab network) every
control needs the token printed at start, sent as ``Authorization: Bearer <token>``.
Whatever the address, a control from a page of another origin is refused (a web page in the
operator's browser must not steer the bench), and on loopback the ``Host`` header must name
this machine (no DNS rebinding).

Roles (issue 21), beyond the loopback: the console's own token (``--token``,
``$PT326_CONSOLE_TOKEN`` or made at start) is the *instructor*'s and steers every bench; a
*student*'s token, from the students file (``--students FILE`` / parameter
``students_file``: one ``NAMESPACE TOKEN`` a line, ``#`` comments), steers only that
namespace's bench. Anyone may watch: the pages, ``GET`` and the WebSocket need no token.
On loopback everyone at this machine is the instructor, as before.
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


INSTRUCTOR = "instructor"
STUDENT = "student"


def _token_problem(token: str) -> str | None:
    if len(token) < 8 or not token.isprintable() or " " in token:
        return "a console token needs at least 8 printable characters, no spaces"
    return None


def read_students(text: str, source: str = "students file") -> dict[str, str]:
    """``NAMESPACE TOKEN`` lines -> {token: "/namespace"}; ValueError naming the bad line."""
    out: dict[str, str] = {}
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 2:
            raise ValueError(f"{source} line {n}: give NAMESPACE TOKEN, got {line!r}")
        ns, token = parts
        problem = _token_problem(token)
        if problem:
            raise ValueError(f"{source} line {n}: {problem}")
        if token in out:
            raise ValueError(f"{source} line {n}: this token is also {out[token]}'s")
        out[token] = "/" + ns.strip("/") if ns.strip("/") else "/"
    return out


class Role:
    """Who a control comes from: the instructor (every bench) or a student (one bench)."""

    def __init__(self, kind: str, namespace: str | None = None) -> None:
        self.kind, self.namespace = kind, namespace

    def refusal(self, benches: list[str]) -> str | None:
        """Why this role may not steer ``benches`` (None: it may)."""
        if self.kind == INSTRUCTOR:
            return None
        others = [b for b in benches if b != self.namespace]
        if not others:
            return None
        return (f"a student's token steers only {self.namespace}; not "
                f"{', '.join(others)} (the instructor's token steers every bench)")

    def __repr__(self) -> str:
        return self.kind if self.namespace is None else f"{self.kind} {self.namespace}"


class AccessPolicy:
    def __init__(self, host: str, token: str | None = None,
                 students: dict[str, str] | None = None) -> None:
        self.host = host
        self.loopback = is_loopback(host)
        self.token_required = not self.loopback
        if self.token_required and not token:
            token = new_token()
        if token is not None and _token_problem(token):
            raise ValueError(_token_problem(token))
        self.token = token
        self.students = dict(students or {})
        if token is not None and token in self.students:
            raise ValueError(f"the instructor's token is also {self.students[token]}'s in "
                             "the students file")

    def role(self, authorization: str | None) -> Role | None:
        """Whose the ``Authorization`` header's token is (None: no known token)."""
        if not self.token_required:
            return Role(INSTRUCTOR)
        if not authorization or not authorization.startswith("Bearer "):
            return None
        given = authorization[len("Bearer "):].strip().encode()
        if hmac.compare_digest(given, self.token.encode()):
            return Role(INSTRUCTOR)
        for token, namespace in self.students.items():
            if hmac.compare_digest(given, token.encode()):
                return Role(STUDENT, namespace)
        return None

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
