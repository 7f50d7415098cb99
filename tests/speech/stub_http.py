"""A local HTTP stub for online backends: http.server on 127.0.0.1 in a thread, no network.

Each test gives a ``reply(method, path, query, headers, body) -> (status, content_type, bytes)``;
requests are recorded for assertions.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit


@contextmanager
def stub_server(reply):
    seen: list[dict] = []

    class Handler(BaseHTTPRequestHandler):
        def _serve(self):
            n = int(self.headers.get("Content-Length") or 0)
            body = self.rfile.read(n) if n else b""
            url = urlsplit(self.path)
            req = {"method": self.command, "path": url.path, "query": parse_qs(url.query),
                   "headers": dict(self.headers), "body": body}
            seen.append(req)
            status, ctype, data = reply(req)
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        do_POST = do_GET = _serve

        def log_message(self, *a):   # keep test output clean
            return

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", seen
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)
