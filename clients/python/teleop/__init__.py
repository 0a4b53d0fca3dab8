"""teleop: a Python client of the teleop haptic-teleoperation service.

- `Station(url, token)`: a master- or slave-station's HTTP API — `status()`, `history(s)`
  (a DataFrame), `mode()`, `set_mode(name)`, `estop()`, `reset()`, `live()`.
- `Netem(url, token)`: the netem relay's — `get()`, `set(down=..., up=..., **both)`, `stats()`.
- `live(url)`: a station's WebSocket (`/api/live`) as an iterator of JSON frames.
- `load_recording(path)`: a station's MCAP recording, one DataFrame per topic.
- `load_run(dir)`: a lab run's (or export's) CSV files, one DataFrame per file.
- `connect_demo(dir)`: the three APIs of a `teleop-lab demo` run, from its endpoints.json.

The token is the `token` argument, else the `TELEOP_API_TOKEN` environment variable; only the
commands (mode, e-stop, reset, netem PUT) need it. docs/API.md describes every endpoint.
"""

from .api import MODES, ApiError, Netem, Station, connect_demo, samples_frame
from .data import Recording, Run, load_recording, load_run
from .live import live, live_samples

__all__ = [
    "MODES",
    "ApiError",
    "Netem",
    "Recording",
    "Run",
    "Station",
    "connect_demo",
    "live",
    "live_samples",
    "load_recording",
    "load_run",
    "samples_frame",
]
__version__ = "0.1.0"
