"""`GET /api/live`: a station's WebSocket as an iterator of decoded JSON frames.

Each frame is a dict, today `{"type": "snapshot", "status": {...}, "samples": [...]}` at
30 Hz (docs/API.md); frames of another `type` are passed on as they come. The socket is
closed when the iteration stops (a `break`, `itertools.islice`, or the generator's `close`).
Uses the `websockets` package's synchronous client.
"""

from __future__ import annotations

import json
import urllib.parse
from typing import Iterator

from websockets.sync.client import connect

from .api import DEFAULT_TIMEOUT_S


def ws_url(url: str) -> str:
    """`http://HOST:PORT` (a station's base URL) → `ws://HOST:PORT/api/live`."""
    parsed = urllib.parse.urlparse(url.rstrip("/"))
    scheme = {"http": "ws", "https": "wss", "ws": "ws", "wss": "wss"}.get(parsed.scheme)
    if scheme is None or not parsed.netloc:
        raise ValueError(f"url {url!r}: expected http://HOST:PORT")
    path = parsed.path if parsed.path.endswith("/api/live") else parsed.path + "/api/live"
    return urllib.parse.urlunparse((scheme, parsed.netloc, path, "", "", ""))


def live(url: str, timeout_s: float = DEFAULT_TIMEOUT_S) -> Iterator[dict]:
    """The station's live frames, decoded, until the server closes the socket or the caller
    stops iterating; a frame not arriving within `timeout_s` raises `TimeoutError`."""
    with connect(ws_url(url), open_timeout=timeout_s, close_timeout=1.0,
                 max_size=16 * 1024 * 1024) as ws:
        while True:
            try:
                message = ws.recv(timeout=timeout_s)
            except TimeoutError:
                raise TimeoutError(f"{ws_url(url)}: no frame within {timeout_s} s") from None
            if isinstance(message, bytes):
                message = message.decode()
            yield json.loads(message)


def live_samples(url: str, timeout_s: float = DEFAULT_TIMEOUT_S) -> Iterator[dict]:
    """The 100 Hz samples of the live frames, one dict at a time, in order."""
    for frame in live(url, timeout_s=timeout_s):
        yield from frame.get("samples") or []
