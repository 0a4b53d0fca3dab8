"""What the client's tests run against, from the environment (tests/tests/python_client.rs
sets it after starting `teleop-lab demo` and `teleop-lab run`):

- TELEOP_MASTER_URL, TELEOP_SLAVE_URL, TELEOP_NETEM_URL, TELEOP_API_TOKEN, TELEOP_DEMO_DIR:
  a running demo (tests/test_live.py);
- TELEOP_RECORDING_DIR (a stopped demo's folder with master.mcap and slave.mcap) and
  TELEOP_RUN_DIR (a `teleop-lab run --out DIR`): tests/test_files.py.

A test whose variables are missing is skipped, or fails when CI is set.
"""

import os

import pytest

import teleop


def need(name: str) -> str:
    value = os.environ.get(name)
    if not value:
        message = f"{name} is not set (tests/tests/python_client.rs sets it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return value


@pytest.fixture(scope="session")
def token() -> str:
    return need("TELEOP_API_TOKEN")


@pytest.fixture(scope="session")
def master(token) -> teleop.Station:
    return teleop.Station(need("TELEOP_MASTER_URL"), token)


@pytest.fixture(scope="session")
def slave(token) -> teleop.Station:
    return teleop.Station(need("TELEOP_SLAVE_URL"), token)


@pytest.fixture(scope="session")
def relay(token) -> teleop.Netem:
    return teleop.Netem(need("TELEOP_NETEM_URL"), token)


@pytest.fixture(scope="session")
def demo_dir() -> str:
    return need("TELEOP_DEMO_DIR")


@pytest.fixture(scope="session")
def recording_dir() -> str:
    return need("TELEOP_RECORDING_DIR")


@pytest.fixture(scope="session")
def run_dir() -> str:
    return need("TELEOP_RUN_DIR")
