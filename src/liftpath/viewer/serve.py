"""Serving one page on localhost, for ``liftpath view``."""

from __future__ import annotations

import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


def make_server(page: str, host: str = "127.0.0.1", port: int = 0) -> ThreadingHTTPServer:
    """A server (not yet serving) that answers ``/`` with ``page``; port 0 picks a free port."""
    body = page.encode("utf-8")

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            if self.path.split("?")[0] not in ("/", "/index.html"):
                self.send_error(HTTPStatus.NOT_FOUND)
                return
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args: object) -> None:
            pass  # quiet: the command prints the address once

    return ThreadingHTTPServer((host, port), Handler)


def server_url(server: ThreadingHTTPServer) -> str:
    """The page's address."""
    host, port = server.server_address[:2]
    return f"http://{host}:{port}/"


def serve_in_background(page: str) -> ThreadingHTTPServer:
    """Serve ``page`` from a daemon thread; call ``shutdown()`` to stop."""
    server = make_server(page)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server
