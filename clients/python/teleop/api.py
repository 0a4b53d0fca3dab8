"""The HTTP API of the stations and of the netem relay (docs/API.md), over the standard library.

Every call is one HTTP request with a timeout. An answer that is not 2xx raises `ApiError`
with the status and the server's JSON `error` text; `GET /api/history` answered 429 (asked too
often) is retried after the server's `Retry-After`, a bounded number of times.
"""

from __future__ import annotations

import json
import os
import time
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Iterator, Mapping

import pandas as pd

#: Seconds one request may take.
DEFAULT_TIMEOUT_S = 10.0
#: The feedback modes a master accepts (`POST /api/mode`).
MODES = ("direct", "spring", "kv", "hc", "wave", "auto")
#: How often a 429 is retried, and the longest `Retry-After` waited for, s.
RETRIES_429 = 5
MAX_RETRY_AFTER_S = 5.0


class ApiError(Exception):
    """A request the server refused: `status` (HTTP code), `message` (its `error` text)."""

    def __init__(self, method: str, url: str, status: int, message: str):
        super().__init__(f"{method} {url}: {status}: {message}")
        self.method = method
        self.url = url
        self.status = status
        self.message = message


def _token(token: str | None) -> str | None:
    if token is not None:
        return token.strip()
    env = os.environ.get("TELEOP_API_TOKEN")
    return env.strip() if env else None


class _Client:
    """What `Station` and `Netem` share: a base URL, a token, JSON over HTTP."""

    def __init__(self, url: str, token: str | None = None, timeout_s: float = DEFAULT_TIMEOUT_S):
        parsed = urllib.parse.urlparse(url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise ValueError(f"url {url!r}: expected http://HOST:PORT, e.g. http://127.0.0.1:7080")
        self.url = url.rstrip("/")
        self.token = _token(token)
        self.timeout_s = timeout_s

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.url!r})"

    def _request(self, method: str, path: str, body: Any = None, auth: bool = False) -> Any:
        url = self.url + path
        headers = {"Accept": "application/json"}
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        if auth:
            if not self.token:
                raise ApiError(method, url, 401, "this call needs the API token: "
                               "give token=... or set TELEOP_API_TOKEN")
            headers["Authorization"] = f"Bearer {self.token}"
        for attempt in range(RETRIES_429 + 1):
            req = urllib.request.Request(url, data=data, method=method, headers=headers)
            try:
                with urllib.request.urlopen(req, timeout=self.timeout_s) as resp:
                    text = resp.read().decode()
                    return json.loads(text) if text else None
            except urllib.error.HTTPError as err:
                text = err.read().decode(errors="replace")
                try:
                    message = json.loads(text).get("error", text)
                except (ValueError, AttributeError):
                    message = text
                if err.code == 429 and attempt < RETRIES_429:
                    try:
                        wait = float(err.headers.get("Retry-After", "1"))
                    except ValueError:
                        wait = 1.0
                    time.sleep(min(max(wait, 0.1), MAX_RETRY_AFTER_S))
                    continue
                raise ApiError(method, url, err.code, message) from None
        raise AssertionError("unreachable")

    def status(self) -> dict:
        """`GET /api/status`: the role, version, uptime and (stations) the loop's latest state."""
        return self._request("GET", "/api/status")

    def openapi(self) -> dict:
        """`GET /api/openapi.json`: the OpenAPI document of this server."""
        return self._request("GET", "/api/openapi.json")

    def metrics(self) -> str:
        """`GET /metrics`: the Prometheus text exposition, as text."""
        req = urllib.request.Request(self.url + "/metrics", headers={"Accept": "text/plain"})
        with urllib.request.urlopen(req, timeout=self.timeout_s) as resp:
            return resp.read().decode()


class Station(_Client):
    """A master- or slave-station's API.

    >>> master = Station("http://127.0.0.1:7080", token)   # doctest: +SKIP
    >>> master.status()["mode"]["active"]                   # doctest: +SKIP
    'hc'
    >>> master.history(5)[["t_s", "f_m_n"]].tail()          # doctest: +SKIP
    """

    def role(self) -> str:
        """`master` or `slave`."""
        return self.status()["role"]

    def mode(self) -> dict:
        """The feedback mode: `{"requested": ..., "active": ...}`."""
        return self.status()["mode"]

    def history_samples(self, seconds: float = 10) -> list[dict]:
        """`GET /api/history?seconds=N`: the last N s of 100 Hz samples, oldest first (dicts)."""
        query = urllib.parse.urlencode({"seconds": seconds})
        return self._request("GET", f"/api/history?{query}").get("samples", [])

    def history(self, seconds: float = 10) -> pd.DataFrame:
        """The last N s of samples as a DataFrame, one row per sample, a column per field
        (`t_s`, `x_m_mm`, `f_m_n`, `k`, ...; `None` where the station has no value)."""
        return samples_frame(self.history_samples(seconds))

    def set_mode(self, mode: str) -> dict:
        """`POST /api/mode` (token; master only, the slave answers 409): switch the mode."""
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
        return self._request("POST", "/api/mode", {"mode": mode}, auth=True)

    def estop(self) -> dict:
        """`POST /api/estop` (token): latch the e-stop."""
        return self._request("POST", "/api/estop", auth=True)

    def reset(self) -> dict:
        """`POST /api/estop/reset` (token): clear the e-stop (the master clears every latch)."""
        return self._request("POST", "/api/estop/reset", auth=True)

    def live(self, timeout_s: float = DEFAULT_TIMEOUT_S) -> Iterator[dict]:
        """`GET /api/live`: the station's 30 Hz snapshots (`{"type", "status", "samples"}`),
        as an iterator; see `teleop.live.live`."""
        from .live import live

        return live(self.url, timeout_s=timeout_s)


class Netem(_Client):
    """The netem relay's API: read and change the impairment per direction.

    >>> relay = Netem("http://127.0.0.1:7082", token)          # doctest: +SKIP
    >>> relay.set(up={"delay_ms": 80, "loss": 0.01})           # doctest: +SKIP
    >>> relay.get()["up"]["delay_ms"]                          # doctest: +SKIP
    80.0
    """

    def get(self) -> dict:
        """`GET /api/netem`: `{"down": {...}, "up": {...}}` (down = master → slave)."""
        return self._request("GET", "/api/netem")

    def set(self, down: Mapping[str, Any] | None = None, up: Mapping[str, Any] | None = None,
            **both: Any) -> dict:
        """`PUT /api/netem` (token). Fields given as keywords apply to each direction, `down=`
        and `up=` to one (they win); fields left out stay. Returns the impairment now."""
        body: dict[str, dict] = {}
        for name, own in (("down", down), ("up", up)):
            fields = dict(both)
            fields.update(own or {})
            if fields:
                body[name] = fields
        if not body:
            raise ValueError("nothing to change: give fields, down= or up=")
        return self._request("PUT", "/api/netem", body, auth=True)

    def stats(self) -> dict:
        """`GET /api/netem/stats`: the counters per direction (and elapsed time, seed, client)."""
        return self._request("GET", "/api/netem/stats")


def samples_frame(samples: list[dict]) -> pd.DataFrame:
    """Samples (history or live frames) as a DataFrame; nested fields are flattened `a.b`."""
    if not samples:
        return pd.DataFrame()
    return pd.json_normalize(samples)


def connect_demo(endpoints: str | os.PathLike) -> tuple[Station, Station, Netem]:
    """The master, the slave and the relay of a `teleop-lab demo` run, from its
    `endpoints.json` (or the run's folder), with the token the demo wrote."""
    path = os.fspath(endpoints)
    if os.path.isdir(path):
        path = os.path.join(path, "endpoints.json")
    with open(path) as f:
        e = json.load(f)
    token = e.get("token")
    missing = [k for k in ("master_http", "slave_http", "netem_http") if not e.get(k)]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} (was the demo run with its HTTP APIs?)")
    return (Station(e["master_http"], token), Station(e["slave_http"], token),
            Netem(e["netem_http"], token))
