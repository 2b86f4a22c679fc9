"""The Tornado/Bokeh server of ``cdem-post serve`` (see the package docstring)."""

from __future__ import annotations

import hmac
import json
import mimetypes
import os
import secrets
from urllib.parse import unquote

from cdem_post.errors import CdemInputError
from cdem_post.serve.registry import Registry
from cdem_post.shared.runfolder import request_stop

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
TOKEN_COOKIE = "cdem_token"


def _token_ok(request, token: str | None) -> bool:
    if token is None:
        return True
    given = None
    args = request.query_arguments.get("token")
    if args:
        given = args[0].decode("utf-8", "replace")
    if given is None:
        cookie = request.cookies.get(TOKEN_COOKIE)
        given = cookie.value if cookie is not None else None
    if given is None:
        auth = request.headers.get("Authorization", "")
        if auth.lower().startswith("token "):
            given = auth[6:].strip()
    return given is not None and hmac.compare_digest(given, token)


def make_server(paths, host: str = "127.0.0.1", port: int = 8050, poll: float = 1.0, token: str | None = None,
                settle: float = 0.5, backend: str = "webgl"):
    """A started :class:`Registry` and a Bokeh :class:`~bokeh.server.server.Server` (not yet listening
    until the IO loop runs). ``token`` None: no token (local hosts only)."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.auth_provider import AuthProvider
    from bokeh.server.server import Server
    from tornado import web
    from tornado.web import OutputTransform

    from cdem_post.serve.app import make_document

    if host not in LOCAL_HOSTS and token is None:
        raise CdemInputError(f"--host {host}: serving beyond this machine needs a token (one is generated when you "
                             "do not give --token)")
    registry = Registry(list(paths), poll=poll, settle=settle)
    registry.start()

    class Gate(OutputTransform):
        """403 for every response to a request without the token; sets the token cookie otherwise."""

        def __init__(self, request):
            super().__init__(request)
            self.ok = _token_ok(request, token)
            self.set_cookie = token is not None and self.ok and "token" in request.query_arguments

        def transform_first_chunk(self, status_code, headers, chunk, finishing):
            if not self.ok:
                headers.clear()
                headers["Content-Type"] = "text/plain; charset=utf-8"
                body = b"403 Forbidden: this server needs its token (open the URL it printed, with ?token=...)\n"
                headers["Content-Length"] = str(len(body))
                return 403, headers, body
            if self.set_cookie:
                headers.add("Set-Cookie", f"{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict")
            return super().transform_first_chunk(status_code, headers, chunk, finishing)

    class Base(web.RequestHandler):
        def prepare(self):
            if not _token_ok(self.request, token):
                raise web.HTTPError(403)

        def check_xsrf_cookie(self):  # the API is for scripts; the token (when any) protects it
            pass

        def served_row(self, name):
            """The row of a served run by its name in the URL; 404 for any other name."""
            row = registry.row(unquote(name))
            if row is None:
                raise web.HTTPError(404)
            return row

        def write_json(self, obj, status: int = 200):
            self.set_status(status)
            self.set_header("Content-Type", "application/json")
            self.finish(json.dumps(obj, default=float))

    class RunsHandler(Base):
        def get(self):
            self.write_json([r.as_json() for r in registry.snapshot()])

    class RunHandler(Base):
        def get(self, name):
            self.write_json(self.served_row(name).as_json())

    class StopHandler(Base):
        def get(self, name):
            self.served_row(name)
            raise web.HTTPError(405)

        def post(self, name):
            row = self.served_row(name)
            if row.status != "running":
                self.write_json({"name": row.name, "stop": False, "reason": f"the run is {row.status}"}, 409)
                return
            request_stop(row.path, "requested over the cdem-post serve API")
            self.write_json({"name": row.name, "stop": True})

    class ReportHandler(Base):
        """A served run's report (``RUN/report/``, as cdem-post batch writes it), file by file."""

        def get(self, name, rel):
            from cdem_post.serve.app import REPORT

            root = os.path.realpath(os.path.join(self.served_row(name).path, os.path.dirname(REPORT)))
            path = os.path.realpath(os.path.join(root, unquote(rel) or "index.html"))
            if os.path.commonpath([root, path]) != root or not os.path.isfile(path):
                raise web.HTTPError(404)
            self.set_header("Content-Type", mimetypes.guess_type(path)[0] or "application/octet-stream")
            with open(path, "rb") as fh:
                self.finish(fh.read())

    class NotFound(Base):
        def get(self, *a):
            raise web.HTTPError(404)

        post = get

    class TokenAuth(AuthProvider):
        """Bokeh's own gate for the page and its websocket: the token, as a query argument or cookie."""

        @property
        def get_user(self):
            return lambda handler: "user" if _token_ok(handler.request, token) else None

        @property
        def get_login_url(self):
            return lambda handler: "/forbidden"

    auth = TokenAuth() if token is not None else None
    app = Application(FunctionHandler(lambda doc: make_document(doc, registry, backend)))
    patterns = [(r"/api/runs/?", RunsHandler), (r"/api/runs/([^/]+)/stop/?", StopHandler),
                (r"/api/runs/([^/]+)/?", RunHandler), (r"/api(/.*)?", NotFound), (r"/forbidden", NotFound),
                (r"/reports/([^/]+)/(.*)", ReportHandler)]
    kw = {}
    if auth is not None:
        kw["auth_provider"] = auth
    origins = [f"{h}:{port}" for h in ("127.0.0.1", "localhost", host)]
    server = Server({"/": app}, port=port, address=host, allow_websocket_origin=origins, extra_patterns=patterns,
                    transforms=[Gate] if token is not None else None, num_procs=1, **kw)
    server.registry = registry
    return server


def serve(paths, host: str = "127.0.0.1", port: int = 8050, poll: float = 1.0, token: str | None = None,
          open_message=print, backend: str = "webgl") -> None:
    """Serve until Ctrl-C (see the package docstring)."""
    if host not in LOCAL_HOSTS and token is None:
        token = secrets.token_urlsafe(24)
    server = make_server(paths, host, port, poll, token, backend=backend)
    server.start()
    url = f"http://{host if ':' not in host else '[' + host + ']'}:{server.port}/"
    open_message(url + (f"?token={token}" if token else ""))
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        pass
    finally:
        server.registry.stop()
        server.stop()
