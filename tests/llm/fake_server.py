"""A fake OpenAI-compatible chat-completions server on 127.0.0.1, and an Observation factory.

The server implements ``POST /v1/chat/completions`` with scripted responses (status,
reply text, delay, raw body, headers) and records every request, so tests can check what
`OpenAIPlanner` sends and how it reacts to rate limits, server errors and slow replies
without touching the internet.
"""

from __future__ import annotations

import json
import select
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from zonoreach.observation import Observation


@dataclass
class Scripted:
    """One scripted response of the fake server."""

    content: str | None = "LVel:[0.1,0.2,0.3] AVel:[0.0,-0.1,0.1]"
    status: int = 200
    delay: float = 0.0
    raw_body: bytes | None = None
    headers: dict[str, str] = field(default_factory=dict)
    echo_auth: bool = False  # put the Authorization header into the error message
    trickle: float = 0.0  # seconds between body bytes (defeats per-read socket timeouts)
    usage: dict[str, int] | None = None  # the completion's "usage" (default 1/1/2 tokens)
    respond: Callable[[Any], str] | None = None  # content computed from the request body


@dataclass
class Recorded:
    """One request received by the fake server."""

    path: str
    headers: dict[str, str]  # keys lower-cased
    body: Any
    time: float


class FakeLLMServer:
    """Threaded chat-completions server bound to 127.0.0.1 on a free port."""

    def __init__(self) -> None:
        self.script: deque[Scripted] = deque()
        self.default = Scripted()
        self.requests: list[Recorded] = []
        self.release = threading.Event()  # set at teardown to wake sleeping handlers
        # While a delayed handler waits it watches its socket: when the client hangs up,
        # the time (monotonic) goes here, so tests can tell a dropped connection from an
        # abandoned one.
        self.hangups: list[float] = []
        self.active = 0  # requests being handled now
        self.max_active = 0  # most requests handled at once
        self._lock = threading.Lock()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
                pass  # keep test output clean

            def do_POST(self) -> None:  # noqa: N802 (http.server API)
                length = int(self.headers.get("Content-Length", "0"))
                raw = self.rfile.read(length)
                try:
                    body: Any = json.loads(raw)
                except ValueError:
                    body = raw
                with outer._lock:
                    outer.requests.append(
                        Recorded(
                            self.path,
                            {k.lower(): v for k, v in self.headers.items()},
                            body,
                            time.monotonic(),
                        )
                    )
                    reply = outer.script.popleft() if outer.script else outer.default
                if self.path != "/v1/chat/completions":
                    reply = Scripted(content="no such route", status=404)
                with outer._lock:
                    outer.active += 1
                    outer.max_active = max(outer.max_active, outer.active)
                try:
                    if reply.delay > 0 and outer._wait_or_hangup(self.connection, reply.delay):
                        return
                    self._respond(reply, body)
                finally:
                    with outer._lock:
                        outer.active -= 1

            def _respond(self, reply: Scripted, body: Any) -> None:
                payload = outer._payload(reply, body, self.headers.get("Authorization", ""))
                try:
                    self.send_response(reply.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    for key, value in reply.headers.items():
                        self.send_header(key, value)
                    self.end_headers()
                    if reply.trickle > 0:
                        for i in range(len(payload)):
                            self.wfile.write(payload[i : i + 1])
                            self.wfile.flush()
                            if outer.release.wait(reply.trickle):
                                return
                    else:
                        self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):
                    with outer._lock:  # the client gave up (timeout test)
                        outer.hangups.append(time.monotonic())

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.httpd.block_on_close = False
        self.port = int(self.httpd.server_address[1])
        self.url = f"http://127.0.0.1:{self.port}/v1"
        self._thread = threading.Thread(
            target=self.httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True
        )
        self._thread.start()

    def _wait_or_hangup(self, conn: socket.socket, delay: float) -> bool:
        """Wait ``delay`` s; return True (and record the time) if the client hangs up first."""
        end = time.monotonic() + delay
        while not self.release.is_set():
            left = end - time.monotonic()
            if left <= 0:
                return False
            readable, _, _ = select.select([conn], [], [], min(left, 0.01))
            if readable:
                try:
                    data = conn.recv(1, socket.MSG_PEEK)
                except OSError:
                    data = b""
                if not data:
                    with self._lock:
                        self.hangups.append(time.monotonic())
                    return True
                time.sleep(0.01)  # unexpected extra bytes: keep waiting
        return True

    @staticmethod
    def _payload(reply: Scripted, body: Any, auth: str) -> bytes:
        if reply.raw_body is not None:
            return reply.raw_body
        if reply.status != 200:
            message = f"scripted error {reply.status}"
            if reply.echo_auth:
                message += f" (credentials seen: {auth})"
            err = {"error": {"message": message, "type": "test_error", "code": reply.status}}
            return json.dumps(err).encode()
        model = body.get("model", "fake") if isinstance(body, dict) else "fake"
        content = reply.respond(body) if reply.respond is not None else reply.content
        completion = {
            "id": "chatcmpl-test",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": model,
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": content},
                    "finish_reason": "stop",
                }
            ],
            "usage": reply.usage
            if reply.usage is not None
            else {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
        }
        return json.dumps(completion).encode()

    def push(self, *replies: Scripted) -> None:
        """Queue scripted replies, served in order before the default reply."""
        with self._lock:
            self.script.extend(replies)

    def close(self) -> None:
        self.release.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(timeout=2.0)


def make_obs(
    *,
    x: float = 0.0,
    y: float = 0.0,
    psi: float = 0.0,
    goal: tuple[float, float] = (3.0, 0.0),
    goal_radius: float = 0.1,
    ranges: np.ndarray | None = None,
    beams: int = 37,
    fov_deg: float = 180.0,
    max_range: float = 3.5,
    horizon: int = 3,
    lo: tuple[float, float] = (0.0, -0.5),
    hi: tuple[float, float] = (0.5, 0.5),
    dt: float = 0.1,
) -> Observation:
    """Return an Observation of a unicycle at (x, y, psi); free lidar unless ``ranges``."""
    angles = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, beams))
    if ranges is None:
        ranges = np.full(beams, max_range)
    return Observation(
        state=np.array([x, y, np.cos(psi), np.sin(psi)]),
        goal=np.array(goal, dtype=float),
        goal_radius=goal_radius,
        lidar_ranges=np.asarray(ranges, dtype=float),
        lidar_angles=angles,
        lidar_max_range=max_range,
        horizon=horizon,
        input_lo=np.array(lo, dtype=float),
        input_hi=np.array(hi, dtype=float),
        dt=dt,
    )
