"""A resident keqa: `keqa serve` keeps the model loaded and a connection open, and answers the
questions `keqa ask` sends it over a Unix socket in keqa's home (``serve.sock``, the user's alone).
A new `keqa ask` process then needs neither torch nor the model: about a fifth of a cold start.

One request per connection, one JSON line each way. The reply is the answer, a KeqaError as the
server met it (the client raises it again: the same line, hint and exit code), or "unserved" (another
database, or a failure of the server's own), and then `keqa ask` works alone, as it does when no
server listens. This module imports nothing heavy: `keqa ask` reads it before it knows it needs torch.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
from pathlib import Path
from typing import Callable

from keqa.errors import BadInput, KeqaError
from keqa.paths import keqa_home

SOCKET_NAME = "serve.sock"
MAX_SOCKET_PATH = 100     # sun_path holds 108 bytes on Linux, 104 on macOS
REPLY_TIMEOUT_S = 60      # a question's programs run under a 2 s statement timeout; the model takes ms
MAX_REQUEST = 1 << 20


def socket_path() -> Path:
    return keqa_home() / SOCKET_NAME


def database() -> str | None:
    """Which database a process talks to: KEQA_DATABASE_URL, or None for the home's embedded server."""
    return os.environ.get("KEQA_DATABASE_URL") or None


def _read_line(sock: socket.socket) -> bytes:
    data = b""
    while not data.endswith(b"\n"):
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
        if len(data) > MAX_REQUEST:
            raise ValueError("a request or reply longer than 1 MB")
    return data


def request(message: dict) -> dict | None:
    """What the server of this home answers to ``message``, or None where no server answers (no
    socket, a stale one, a server gone, another database): the caller then works alone. A KeqaError
    the server met is raised here as it was there."""
    path = socket_path()
    if not path.is_socket():
        return None
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            sock.settimeout(REPLY_TIMEOUT_S)
            sock.connect(str(path))
            sock.sendall(json.dumps({**message, "database": database()}).encode() + b"\n")
            reply = json.loads(_read_line(sock))
    except (OSError, ValueError):
        return None
    if not isinstance(reply, dict):
        return None
    if isinstance(reply.get("error"), dict):
        error = reply["error"]
        err = KeqaError(str(error.get("message")), error.get("hint"))
        err.exit_code = int(error.get("exit_code", 1))
        raise err
    return reply.get("answer") if isinstance(reply.get("answer"), dict) else None


def _answers(path: Path) -> bool:
    """Whether a server listens on ``path``."""
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            sock.settimeout(2)
            sock.connect(str(path))
        return True
    except OSError:
        return False


def listen() -> tuple[socket.socket, Path]:
    """The bound, listening socket of this home; BadInput if a server already serves it."""
    path = socket_path()
    if len(str(path)) > MAX_SOCKET_PATH:
        raise BadInput(f"keqa's home {path.parent} is too long a path for a Unix socket",
                       hint=f"set KEQA_HOME to a folder whose path is under {MAX_SOCKET_PATH - len(SOCKET_NAME)} characters")
    if path.is_socket() and _answers(path):
        raise BadInput(f"a keqa server already serves {path}", hint="keqa ask talks to it; stop it first to start another")
    if path.exists() or path.is_symlink():
        if not path.is_socket():
            raise BadInput(f"{path} is in the way of keqa's socket: it is no socket", hint="move or remove it")
        path.unlink()   # a socket no server listens on: one that stopped without cleaning up
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    mask = os.umask(0o177)   # the socket is the user's alone
    try:
        sock.bind(str(path))
    finally:
        os.umask(mask)
    sock.listen(16)
    return sock, path


def serve(sock: socket.socket, path: Path, handle: Callable[[dict], dict]) -> None:
    """Answer requests one at a time until SIGTERM or Ctrl-C; then remove the socket (if still ours).
    ``handle`` turns a request into a reply and raises nothing."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    inode = path.stat().st_ino
    try:
        while True:
            conn, _ = sock.accept()
            with conn:
                conn.settimeout(REPLY_TIMEOUT_S)
                try:
                    message = json.loads(_read_line(conn))
                    if not isinstance(message, dict):
                        raise ValueError("a request is a JSON object")
                except (OSError, ValueError) as err:
                    _send(conn, {"unserved": f"unreadable request: {err}"})
                    continue
                if message.get("database") != database():
                    _send(conn, {"unserved": "this server answers on another database"})
                    continue
                _send(conn, handle(message))
    finally:
        sock.close()
        try:
            if path.stat().st_ino == inode:
                path.unlink()
        except OSError:
            pass


def _send(conn: socket.socket, reply: dict) -> None:
    try:
        line = json.dumps(reply)
    except (TypeError, ValueError):   # an answer JSON cannot hold: the client works alone
        line = json.dumps({"unserved": "the answer is no JSON value"})
    try:
        conn.sendall(line.encode() + b"\n")
    except OSError:   # the client went away (interrupted): nothing to tell it
        pass


def error_reply(err: KeqaError) -> dict:
    return {"error": {"message": err.message, "hint": err.hint, "exit_code": err.exit_code}}
