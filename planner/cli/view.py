"""``paintplan view PLAN_DIR``: play a plan folder in 3D in the browser (its replay.html).

Writes ``replay.html`` when the folder has none (or with ``--rewrite``), then opens it with
:mod:`webbrowser`; ``--serve`` serves the folder on 127.0.0.1 instead (for browsers that
restrict ``file://`` pages) and prints the URL: only the folder's own regular files, no
listings, no links; ``--no-open`` opens nothing (headless).
"""

from __future__ import annotations

import argparse
import http.server
import mimetypes
import os
import shutil
import stat
import urllib.parse
import webbrowser
from pathlib import Path

from planner.errors import PlanFormatError, SettingsError
from planner.view.replay import write_replay

REPLAY_NAME = "replay.html"


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``view`` on the main parser's subcommands."""
    p = subparsers.add_parser("view", help="play a plan folder in 3D in the browser")
    p.add_argument("plan_dir", metavar="PLAN_DIR", help="folder written by `paintplan plan`")
    p.add_argument("--serve", action="store_true", help="serve the folder on 127.0.0.1")
    p.add_argument(
        "--port", type=int, default=0, help="port for --serve, 0 to 65535 (default 0: any free)"
    )
    p.add_argument("--no-open", action="store_true", help="do not start a browser")
    p.add_argument("--rewrite", action="store_true", help="write replay.html even if present")
    p.set_defaults(func=run)


def ensure_replay(plan_dir: str | Path, rewrite: bool = False) -> Path:
    """``PLAN_DIR/replay.html``, written first when missing (or ``rewrite``).

    Raises:
        PlanFormatError: not a plan folder, or its files are malformed.
    """
    d = Path(plan_dir)
    if not (d / "plan.json").is_file():
        raise PlanFormatError(f"{d}: not a plan folder (no plan.json)")
    path = d / REPLAY_NAME
    if rewrite or not path.is_file():
        write_replay(d, path)
    return path


class PlanFolderHandler(http.server.BaseHTTPRequestHandler):
    """GET/HEAD of the plan folder's own regular files, by name, and nothing else.

    ``/`` redirects to ``replay.html``; a name with a ``/`` (a subfolder or ``..``), a
    symbolic link (even to a file inside), a directory or any other non-regular file is
    404: no listings, no way out of the folder. The file is opened without following
    links (``O_NOFOLLOW``) and checked regular on the open descriptor (``fstat``), so a
    file swapped for a link after the check is not served either. No request log.
    """

    folder: Path  # set by make_server's subclass
    server_version = "paintplan"

    def log_message(self, format: str, *args: object) -> None:
        pass

    def do_GET(self) -> None:
        self._send(body=True)

    def do_HEAD(self) -> None:
        self._send(body=False)

    def _send(self, body: bool) -> None:
        name = urllib.parse.unquote(urllib.parse.urlsplit(self.path).path)
        if name == "/":
            self.send_response(302)
            self.send_header("Location", f"/{REPLAY_NAME}")
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        name = name[1:] if name.startswith("/") else name
        fd = self._open(name)
        if fd is None:
            self.send_error(404, "not a file of the plan folder")
            return
        with os.fdopen(fd, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            self.send_response(200)
            kind = mimetypes.guess_type(name)[0] or "application/octet-stream"
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(size))
            self.end_headers()
            if body:
                shutil.copyfileobj(f, self.wfile)

    def _open(self, name: str) -> int | None:
        """A read-only descriptor of the folder's regular file ``name``, else None."""
        if not name or "/" in name or "\\" in name or name in (".", "..") or "\0" in name:
            return None
        try:
            fd = os.open(self.folder / name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except OSError:  # missing, a link (ELOOP), no permission
            return None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            return None
        return fd


def make_server(plan_dir: str | Path, port: int = 0) -> http.server.ThreadingHTTPServer:
    """An HTTP server of ``plan_dir``'s own files (:class:`PlanFolderHandler`) on 127.0.0.1
    (``port`` 0: any free port), not started.

    Raises:
        SettingsError: ``port`` is not 0 to 65535, or cannot be listened on.
    """
    if not 0 <= port <= 65535:
        raise SettingsError(f"--port: must be 0 to 65535, got {port}")
    handler = type("Handler", (PlanFolderHandler,), {"folder": Path(plan_dir).resolve()})
    try:
        return http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    except OSError as exc:
        raise SettingsError(f"--port {port}: cannot listen on 127.0.0.1 ({exc.strerror})") from None


def run(args: argparse.Namespace) -> int:
    """The ``view`` command; returns the exit code."""
    if args.serve and not 0 <= args.port <= 65535:
        raise SettingsError(f"--port: must be 0 to 65535, got {args.port}")
    path = ensure_replay(args.plan_dir, args.rewrite)
    if not args.serve:
        url = path.resolve().as_uri()
        print(f"replay: {path}", flush=True)
        if not args.no_open and not webbrowser.open(url):
            print(f"no browser found; open {url}", flush=True)
        return 0
    server = make_server(path.parent, args.port)
    url = f"http://127.0.0.1:{server.server_address[1]}/{REPLAY_NAME}"
    print(f"serving {path.parent} at {url} (Ctrl-C to stop)", flush=True)
    if not args.no_open:
        webbrowser.open(url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0
