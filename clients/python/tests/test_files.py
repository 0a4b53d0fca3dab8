"""Recordings and lab runs as DataFrames: a stopped demo's MCAP files (complete), one cut
short, and a `teleop-lab run` folder."""

import os
import shutil

import pandas as pd

import teleop


def test_a_stations_recording_is_one_dataframe_per_topic(recording_dir):
    for role in ("master", "slave"):
        rec = teleop.load_recording(os.path.join(recording_dir, f"{role}.mcap"))
        assert rec.complete, rec.stopped_by
        assert rec.role == role
        samples = rec[f"/{role}/sample"]
        assert len(samples) > 100, rec
        assert samples["log_time_ns"].dtype == "int64"
        assert samples["t_s"].is_monotonic_increasing
        assert rec.schemas[f"/{role}/sample"]["type"] == "object"
        assert all(isinstance(df, pd.DataFrame) for df in rec.values())


def test_a_recording_cut_short_loads_up_to_its_last_complete_chunk(recording_dir, tmp_path):
    whole = os.path.join(recording_dir, "master.mcap")
    cut = tmp_path / "cut.mcap"
    size = os.path.getsize(whole)
    with open(whole, "rb") as src, open(cut, "wb") as dst:
        dst.write(src.read(int(size * 0.6)))
    full = teleop.load_recording(whole)["/master/sample"]
    rec = teleop.load_recording(cut)
    assert not rec.complete and rec.stopped_by
    part = rec["/master/sample"]
    assert 0 < len(part) < len(full)
    # What was read is what the whole file holds, from its start.
    pd.testing.assert_frame_equal(part, full.iloc[: len(part)].reset_index(drop=True))


def test_a_lab_run_is_one_dataframe_per_csv(run_dir):
    run = teleop.load_run(run_dir)
    assert {"master", "slave"} <= set(run), run
    for name in ("master", "slave"):
        df = run[name]
        assert list(df.columns[:4]) == ["time_s", "x_mm", "xdot_mm_s", "force_n"], df.columns
        assert len(df) > 100 and df["time_s"].is_monotonic_increasing
    assert run.summary["mode"] == "hc"
    copy = shutil.copytree(run_dir, os.path.join(os.path.dirname(run_dir), "copy"))
    os.remove(os.path.join(copy, "summary.json"))
    assert teleop.load_run(copy).summary is None
