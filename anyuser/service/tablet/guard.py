"""Who may use the tablet server: Host and Origin allow-lists, the JSON content type, the session
token beyond loopback. An ASGI middleware: a refusal never reaches the app."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import json
import secrets
from collections.abc import Iterable
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
TOKEN_HEADER = "x-anyuser-token"
OPERATOR_HEADER = "x-anyuser-operator"
CLIENT_HEADER = "x-anyuser-client"  # a script's own id for the jobs it submits (a page has a cookie)
TOKEN_COOKIE, OPERATOR_COOKIE, CLIENT_COOKIE = "anyuser_token", "anyuser_operator", "anyuser_client"
PAGES = ("/", "/index.html")  # where a token in the URL is taken (once: it goes into a cookie)


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _host_only(value: str) -> str:
    """``host[:port]`` → host (IPv6 in brackets too), lower case."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


# every response: never framed (the tokenless loopback page could be, by any site), types never
# sniffed, the page's own scripts, styles and API only (its photos are data: URLs)
SECURITY_HEADERS = (
    (b"x-frame-options", b"DENY"),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"content-security-policy",
     b"default-src 'self'; img-src 'self' data: blob:; script-src 'self'; style-src 'self'; "
     b"connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'; object-src 'none'"),
)


class Guard:
    """ASGI middleware in front of the tablet app.

    Args:
        app: The ASGI app.
        allowed_hosts: Host names (and addresses) this server answers to: ``Host`` must be one of
            them (a page on another name that resolves here is a DNS-rebinding attack), and an
            ``Origin``, when a browser sends one, must be one of them too.
        token: The session token every ``/api`` request must carry (header ``X-AnyUser-Token``
            or the page's cookie, set when the page loads with it in its URL; never in an API
            URL); None: no token needed.
        port: The port the server listens on: an ``Origin`` must name it too (a page another
            program on this machine serves is another origin).
        operator_token: What makes a request an operator's (header ``X-AnyUser-Operator`` or the
            page's cookie): they may cancel anyone's job, read every job and resume after an
            e-stop. None: a tokenless loopback page is the operator's.
        secure: Served over TLS (cookies are ``Secure``).
    """

    def __init__(self, app: Any, allowed_hosts: Iterable[str], token: str | None, *, port: int | None = None,
                 operator_token: str | None = None, secure: bool = False):
        self.app = app
        self.allowed = frozenset(h.lower() for h in allowed_hosts)
        self.token = token
        self.port = port
        self.operator_token = operator_token
        self.secure = secure

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        async def send_hardened(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *SECURITY_HEADERS]}
            await send(message)

        refusal = self.check(scope)
        if refusal is not None:
            status, code, message, field = refusal
            await _error(send_hardened, status, code, message, field)
            return
        headers = _headers(scope)
        cookies = _cookies(headers)
        scope["anyuser"] = self.identity(headers, cookies)
        if scope.get("path") in PAGES:  # the page: its token (from the URL, once) into cookies
            sets = self.page_cookies(scope, cookies)
            if sets:
                page_send = send_hardened

                async def send_hardened(message: dict[str, Any]) -> None:
                    if message["type"] == "http.response.start":
                        message = {**message, "headers": [*message.get("headers", []), *sets]}
                    await page_send(message)
        await self.app(scope, receive, send_hardened)

    def identity(self, headers: dict[str, str], cookies: dict[str, str]) -> dict[str, Any]:
        """Who is asking: ``owner`` (the page's, or a script's own, id; None: none given) and
        ``operator`` (the operator token, or, with none configured, a tokenless loopback page)."""
        client = cookies.get(CLIENT_COOKIE) or headers.get(CLIENT_HEADER)
        owner = None if not client else "tablet-" + hashlib.sha256(client.encode()).hexdigest()[:16]
        if self.operator_token is None:
            operator = self.token is None  # the loopback page, as every local process may
        else:
            given = headers.get(OPERATOR_HEADER) or cookies.get(OPERATOR_COOKIE) or ""
            operator = hmac.compare_digest(given.encode(), self.operator_token.encode())
        return {"owner": owner, "operator": operator}

    def page_cookies(self, scope: dict[str, Any], cookies: dict[str, str]) -> list[tuple[bytes, bytes]]:
        """Set-Cookie headers for the page: its own id (the owner of what it submits), and the
        session or operator token its URL carried (the page then takes it out of the URL)."""
        attrs = "; Path=/; HttpOnly; SameSite=Strict" + ("; Secure" if self.secure else "")
        out = []
        if CLIENT_COOKIE not in cookies:
            out.append(f"{CLIENT_COOKIE}={secrets.token_urlsafe(18)}{attrs}")
        q = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        for name, want, cookie in (("token", self.token, TOKEN_COOKIE),
                                   ("operator", self.operator_token, OPERATOR_COOKIE)):
            given = (q.get(name) or [""])[0]
            if want is not None and given and hmac.compare_digest(given.encode(), want.encode()):
                out.append(f"{cookie}={given}{attrs}")
        return [(b"set-cookie", c.encode("latin-1")) for c in out]

    def check(self, scope: dict[str, Any]) -> tuple[int, str, str, str | None] | None:
        headers = _headers(scope)
        host = _host_only(headers.get("host", ""))
        if host not in self.allowed:
            return 421, "host_not_allowed", f"this server does not answer to host {host!r}", "Host"
        origin = headers.get("origin")
        if origin is not None and origin != "null":
            o = urlsplit(origin)
            try:
                o_port = o.port or {"http": 80, "https": 443}.get(o.scheme)
            except ValueError:
                o_port = None
            if (
                o.scheme not in ("http", "https")
                or (o.hostname or "").lower() not in self.allowed
                or (self.port is not None and o_port != self.port)
            ):
                return 403, "origin_not_allowed", f"requests from {origin} are not allowed", "Origin"
        elif origin == "null":
            return 403, "origin_not_allowed", "requests from an opaque origin are not allowed", "Origin"
        path: str = scope.get("path", "")
        if not path.startswith("/api/"):
            return None
        # a page of another site may not reach the API even where it sends no Origin (an <img> or a
        # link: a GET of a photo would move an idle AIDAL's head); browsers say where it came from
        site = headers.get("sec-fetch-site")
        if site is not None and site not in ("same-origin", "none"):
            return 403, "cross_site", f"API requests from a {site} page are not allowed", "Sec-Fetch-Site"
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if "token" in query or "operator" in query:
            # URLs end up in logs, histories and Referer headers: the page put it into a cookie
            return (401, "token_in_url", "a token goes in the X-AnyUser-Token (or X-AnyUser-Operator) "
                    "header or the page's cookie, never in an API URL", "token")
        if self.token is not None:
            given = headers.get(TOKEN_HEADER) or _cookies(headers).get(TOKEN_COOKIE) or ""
            if not hmac.compare_digest(given.encode(), self.token.encode()):
                return (
                    401,
                    "token_required",
                    "this tablet server needs its session token (open the URL it printed at start)",
                    "token",
                )
        if scope.get("method") == "POST":
            ctype = headers.get("content-type", "").split(";", 1)[0].strip().lower()
            if ctype != "application/json":
                return (
                    415,
                    "json_required",
                    f"an API POST must be application/json, not {ctype or 'none'}",
                    "Content-Type",
                )
        return None


def _headers(scope: dict[str, Any]) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}


def _cookies(headers: dict[str, str]) -> dict[str, str]:
    jar = SimpleCookie()
    try:
        jar.load(headers.get("cookie", ""))
    except CookieError:
        return {}
    return {k: m.value for k, m in jar.items()}


async def _error(send: Any, status: int, code: str, message: str, field: str | None) -> None:
    body = json.dumps(
        {"schema": "anyuser.error/1", "code": code, "message": message, "field": field}
    ).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"cache-control", b"no-store"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
