"""A local HTTP server for the viewer test: the page and its npm packages from one folder, and
the files under test (logs, layouts) at paths of their own.

The app reads a remote MCAP file with HTTP Range requests (it asks for the summary at the end of
the file first, then for the chunks it needs), so the server answers `Range: bytes=a-b` with 206
Partial Content, and says `Accept-Ranges: bytes`. Everything is served from one origin
(127.0.0.1 and one port), so no CORS is needed; the server still says
`Access-Control-Allow-Origin: *` so that a page from elsewhere could read the files too.
Only GET and HEAD; it listens on the loopback interface only, on a free port.
"""

from __future__ import annotations

import re
import threading
from contextlib import contextmanager
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Iterator
from urllib.parse import unquote, urlsplit

TYPES = {".html": "text/html", ".js": "text/javascript", ".json": "application/json", ".wasm": "application/wasm",
         ".css": "text/css", ".png": "image/png", ".svg": "image/svg+xml", ".woff2": "font/woff2"}
_RANGE = re.compile(r"bytes=(\d*)-(\d*)$")


class FileServer(ThreadingHTTPServer):
    """Serves the folder `root`, and the files of `files` ({url path: file}, which may change
    while it runs) at their own paths."""

    daemon_threads = True

    def __init__(self, root: Path):
        super().__init__(("127.0.0.1", 0), _Handler)
        self.root = root.resolve()
        self.files: dict[str, Path] = {}
        self.requests: list[str] = []  # "GET /path bytes=a-b -> status", for diagnostics

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}"

    def resolve(self, path: str) -> Path | None:
        if path in self.files:
            return self.files[path]
        found = (self.root / path.lstrip("/")).resolve()
        return found if found.is_relative_to(self.root) and found.is_file() else None


class _Handler(BaseHTTPRequestHandler):
    server: FileServer

    def do_GET(self):
        self._answer(body=True)

    def do_HEAD(self):
        self._answer(body=False)

    def _answer(self, body: bool):
        file = self.server.resolve(unquote(urlsplit(self.path).path))
        if file is None:
            self._status(HTTPStatus.NOT_FOUND)
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        size = file.stat().st_size
        first, last = 0, size - 1
        asked = self.headers.get("Range")
        if asked is not None:
            matched = _RANGE.match(asked.strip())
            if matched is None or matched[1] == matched[2] == "":
                return self._unsatisfiable(size)
            if matched[1] == "":  # the last N bytes
                first = max(size - int(matched[2]), 0)
            else:
                first = int(matched[1])
                last = min(int(matched[2]), size - 1) if matched[2] else size - 1
            if first > last or first >= size:
                return self._unsatisfiable(size)
            self._status(HTTPStatus.PARTIAL_CONTENT)
            self.send_header("Content-Range", f"bytes {first}-{last}/{size}")
        else:
            self._status(HTTPStatus.OK)
        self.send_header("Content-Type", TYPES.get(file.suffix, "application/octet-stream"))
        self.send_header("Content-Length", str(last - first + 1))
        self.send_header("Accept-Ranges", "bytes")
        self.send_header("Access-Control-Allow-Origin", "*")
        self.send_header("Access-Control-Expose-Headers", "Content-Range, Content-Length, Accept-Ranges")
        # the packages may be kept by the browser between pages; the files under test may not
        self.send_header("Cache-Control", "max-age=3600" if file.is_relative_to(self.server.root) else "no-store")
        self.end_headers()
        if body:
            with open(file, "rb") as stream:
                stream.seek(first)
                try:
                    self.wfile.write(stream.read(last - first + 1))
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the browser stopped reading (it cancels reads it no longer needs)

    def _unsatisfiable(self, size: int):
        self._status(HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE)
        self.send_header("Content-Range", f"bytes */{size}")
        self.send_header("Content-Length", "0")
        self.end_headers()

    def _status(self, status: HTTPStatus):
        self.server.requests.append(f"{self.command} {self.path} {self.headers.get('Range', '')} -> {status.value}")
        self.send_response(status)

    def log_message(self, format, *args):  # the requests are kept in server.requests instead
        pass


@contextmanager
def serving(root: Path) -> Iterator[FileServer]:
    """A FileServer on a free loopback port, in a thread, for the duration of the block."""
    server = FileServer(root)
    thread = threading.Thread(target=server.serve_forever, name="viewer-http", daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()
        thread.join()
