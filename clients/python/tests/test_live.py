"""The client against a running demo: status, history, mode, e-stop, reset, the relay's
impairment and counters, the live WebSocket. Every wait is bounded."""

import itertools
import time

import pandas as pd
import pytest

import teleop

WAIT_S = 15.0


def until(what, check, within=WAIT_S):
    """Polls `check()` until it returns a truthy value (returned), or fails naming `what`."""
    deadline = time.monotonic() + within
    last = None
    while time.monotonic() < deadline:
        last = check()
        if last:
            return last
        time.sleep(0.1)
    pytest.fail(f"{what} within {within} s (last: {last!r})")


def test_each_server_says_its_role(master, slave, relay):
    assert master.role() == "master"
    assert slave.role() == "slave"
    assert relay.status()["role"] == "netem"
    assert master.status()["link"]["connected"] is True
    assert "paths" in master.openapi()
    assert "# TYPE" in slave.metrics()


def test_history_is_a_dataframe_of_samples_oldest_first(slave):
    df = slave.history(2)
    assert isinstance(df, pd.DataFrame)
    assert len(df) > 50, df
    assert {"t_s", "f_s_n", "x_s_mm"} <= set(df.columns), df.columns
    assert df["t_s"].is_monotonic_increasing
    with pytest.raises(teleop.ApiError) as err:
        slave.history(0)
    assert err.value.status == 400 and "seconds" in err.value.message


def test_history_asked_too_often_waits_for_the_servers_retry_after(slave):
    # Beyond the per-client burst the server answers 429 with Retry-After; the client waits
    # and asks again, so every call returns samples (bounded: a few seconds).
    started = time.monotonic()
    for _ in range(8):
        assert len(slave.history(1)) > 0
    assert time.monotonic() - started < 60


def test_the_mode_switches_on_both_and_the_slave_refuses_to_choose(master, slave):
    assert master.mode()["active"] == "hc"
    master.set_mode("kv")
    until("the master renders kv", lambda: master.mode()["active"] == "kv")
    until("the slave runs kv", lambda: slave.mode()["active"] == "kv")
    with pytest.raises(teleop.ApiError) as err:
        slave.set_mode("hc")
    assert err.value.status == 409
    with pytest.raises(ValueError):
        master.set_mode("telepathy")
    master.set_mode("hc")
    until("back to hc", lambda: master.mode()["active"] == "hc")


def test_estop_latches_on_both_and_reset_clears_it(master, slave):
    master.estop()
    until("the master's latch", lambda: master.status()["safety"]["estop_latched"])
    until("the slave holds the master's latch", lambda: slave.status()["safety"]["estop_latched"])
    master.reset()
    until("the latch cleared", lambda: not master.status()["safety"]["estop_latched"])
    until("the slave's cleared", lambda: not slave.status()["safety"]["estop_latched"])


def test_commands_need_the_right_token(master, relay):
    wrong = teleop.Station(master.url, "0" * 32)
    with pytest.raises(teleop.ApiError) as err:
        wrong.estop()
    assert err.value.status == 401
    assert master.status()["safety"]["estop_latched"] is False
    with pytest.raises(teleop.ApiError) as err:
        teleop.Netem(relay.url, "0" * 32).set(loss=0.5)
    assert err.value.status == 401


def test_the_relay_impairment_is_read_and_changed_per_direction(relay):
    before = relay.get()
    assert before["down"]["delay_ms"] == 20.0 and before["up"]["delay_ms"] == 20.0
    now = relay.set(up={"delay_ms": 33.5}, loss=0.02)
    assert now["up"]["delay_ms"] == 33.5 and now["down"]["delay_ms"] == 20.0
    assert relay.get()["down"]["loss"] == 0.02 and relay.get()["up"]["loss"] == 0.02
    with pytest.raises(teleop.ApiError) as err:
        relay.set(down={"loss": 2})
    assert err.value.status == 400 and "loss" in err.value.message
    relay.set(delay_ms=20.0, loss=0.0)
    assert relay.get() == before
    # Counters per direction; their names are the relay's (docs/API.md), so only their shape
    # is relied on here: whole numbers, some of them growing with the traffic.
    stats = relay.stats()
    for direction in ("down", "up"):
        counts = [v for v in stats[direction].values() if isinstance(v, int)]
        assert counts and max(counts) > 0, stats[direction]


def test_live_is_an_iterator_of_frames_with_samples(master):
    frames = list(itertools.islice(master.live(), 6))
    assert len(frames) == 6
    assert all(f["status"]["role"] == "master" for f in frames)
    times = [s["t_s"] for f in frames for s in f["samples"]]
    assert len(times) > 5, frames
    assert times == sorted(times)
    samples = list(itertools.islice(teleop.live_samples(master.url), 20))
    assert len(samples) == 20 and all("f_m_n" in s for s in samples)
    assert teleop.samples_frame(samples)["t_s"].is_monotonic_increasing


def test_connect_demo_finds_the_three_apis(demo_dir):
    m, s, n = teleop.connect_demo(demo_dir)
    assert (m.role(), s.role(), n.status()["role"]) == ("master", "slave", "netem")
    assert m.token and len(m.token) == 32
