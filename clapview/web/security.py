"""What `clapview web serve` tells a browser and whom it answers, around its routes:
- every reply carries a Content-Security-Policy that lets the page run only its own files
  (no inline script or style, no eval, no other origin: the site needs none of them), may
  not be framed, and sends no Referer; and X-Content-Type-Options: nosniff;
- a request naming a host the server was not started for is refused (400) before any route
  (Starlette's TrustedHostMiddleware): a web page elsewhere cannot reach a loopback server
  through a name of its own that resolves to 127.0.0.1 (DNS rebinding);
- no file or folder of the site whose name begins with a dot is served (`.env`, `.git/`,
  the signing key of its participant links): 404, as for a file that is not there.
"""

import socket
from pathlib import Path

from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.staticfiles import StaticFiles

CONTENT_SECURITY_POLICY = "; ".join((
    "default-src 'self'", "script-src 'self'", "style-src 'self'", "img-src 'self' data:",
    "font-src 'self' data:",  # jsPsych's stylesheet embeds its Open Sans as data: URLs
    "connect-src 'self'", "object-src 'none'", "base-uri 'none'", "form-action 'self'",
    "frame-ancestors 'none'"))
HEADERS = {"content-security-policy": CONTENT_SECURITY_POLICY,
           "x-content-type-options": "nosniff",
           "x-frame-options": "DENY",  # frame-ancestors for browsers without CSP level 2
           "referrer-policy": "no-referrer"}
LOOPBACK = ("127.0.0.1", "localhost", "::1")
WILDCARDS = ("", "0.0.0.0", "::")


def allowed_hosts(host, more=()):
    """The names a request's Host may give: loopback's, the address the server listens on,
    and `more` (public names it is reached by); for a server on every interface, also the
    machine's own name."""
    names = [*LOOPBACK, *more]
    if host in WILDCARDS:
        names += [socket.gethostname(), socket.getfqdn()]
    else:
        names.append(host)
    # a Host header writes an IPv6 address in brackets: [::1]:8000
    return list(dict.fromkeys(f"[{name}]" if ":" in name else name.lower() for name in names))


class SecurityHeaders:
    """ASGI middleware: HEADERS on every HTTP reply, whichever route made it."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                given = {name.lower() for name, _ in message.get("headers", [])}
                message["headers"] = list(message.get("headers", [])) + [
                    (name.encode(), value.encode()) for name, value in HEADERS.items()
                    if name.encode() not in given]
            await send(message)

        await self.app(scope, receive, send_with_headers)


def middleware(hosts):
    """The server's middleware, outermost first: hosts checked, then headers on every
    reply (the host's refusal included)."""
    return [Middleware(SecurityHeaders),
            Middleware(TrustedHostMiddleware, allowed_hosts=list(hosts), www_redirect=False)]


class SiteFiles(StaticFiles):
    """StaticFiles of the site folder less every name that begins with a dot."""

    def lookup_path(self, path):
        if any(part.startswith(".") for part in Path(path).parts):
            return "", None
        return super().lookup_path(path)


# The experimenter's status page: its secret comes in a header or the page's form, never in
# the URL (a URL is kept in a browser's history, a proxy's log, a shared screenshot), and
# neither the page nor its form is cached
NO_STORE = {"cache-control": "no-store"}
SECRET_HEADER = "x-clapview-secret"
STATUS_FORM = ("<!DOCTYPE html><html lang='en'><meta charset='utf-8'><title>clapview: status"
               "</title><form method='post' action='/status'><label>The status page's secret "
               "(printed when the server started): <input type='password' name='secret' "
               "autocomplete='off' required></label> <button>Show</button></form></html>")
MAX_FORM = 1024  # bytes of the status form's body


async def given_secret(request):
    """The secret a status request gives (its X-Clapview-Secret header, or the form's
    field), or None where it gives none; ValueError for a form over MAX_FORM bytes."""
    from urllib.parse import parse_qs

    if SECRET_HEADER in request.headers:
        return request.headers[SECRET_HEADER]
    if request.method != "POST":
        return None
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_FORM:
            raise ValueError(f"the status form is over {MAX_FORM} bytes")
    values = parse_qs(body.decode("utf-8", errors="replace")).get("secret")
    return values[0] if values else ""
