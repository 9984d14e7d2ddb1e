"""The canonical flight table: alignment, gaps/segments, derivatives, metadata, Parquet."""

from __future__ import annotations

import numpy as np
import pytest
from test_logs_synth import Flight, make_typestore, sim_bag, sim_messages, write_rosbag

from spinid.errors import LogError
from spinid.logs import concat_tables, read_log, read_table, schema, write_table
from spinid.logs.derivatives import FiniteDifference, SavitzkyGolay, make_differentiator


@pytest.fixture(scope="module")
def flight():
    return Flight()


@pytest.fixture(scope="module")
def sim_mcap(tmp_path_factory, flight):
    return sim_bag(tmp_path_factory.mktemp("sim"), flight, "mcap")


@pytest.fixture(scope="module")
def table(sim_mcap):
    return read_log(sim_mcap)


def err(df, cols, truth):
    return float(np.abs(df[cols].to_numpy() - truth).max())


def test_sim_round_trip_matches_truth(table, flight):
    t = table[schema.TIME].to_numpy()
    meta = table.attrs["spinid"]
    assert meta["profile"] == "spinid-sim" and meta["rate_hz"] == 500.0
    assert meta["start_time_ns"] == 0 and t[0] == 0.0 and np.allclose(np.diff(t), 1 / 500)
    assert meta["warnings"] == [] and meta["unavailable"] == {}
    assert err(table, schema.ANGULAR_RATE, flight.omega_b(t)) < 1e-12      # 500 Hz = grid
    assert err(table, schema.SPECIFIC_FORCE, flight.specific_force_b(t)) < 1e-12
    assert err(table, schema.POSITION, flight.position(t)) < 2e-4          # 100 Hz, linear
    assert err(table, schema.VELOCITY, flight.velocity(t)) < 2e-4          # body -> world
    assert err(table, schema.QUATERNION, flight.quaternion(t)) < 5e-5      # slerp at 100 Hz
    assert err(table, schema.rotor_speed(3), flight.rotor_speeds(t)) < 2e-3
    assert err(table, schema.ANGULAR_ACCELERATION_LOGGED, flight.omega_dot_b(t)) < 1e-9
    assert err(table, schema.REFERENCE_POSITION, flight.position(t)) < 2e-3
    v = table[schema.BATTERY].to_numpy()
    np.testing.assert_allclose(v, 16.0 - 0.05 * t, atol=1e-9)


def test_commands_are_zero_order_held(table, flight):
    t = table[schema.TIME].to_numpy()
    held_100 = np.floor(t * 100 + 1e-9) / 100
    held_50 = np.floor(t * 50 + 1e-9) / 50
    np.testing.assert_allclose(table[schema.thrust_command(3)], flight.thrust(held_100),
                               rtol=1e-12)
    np.testing.assert_allclose(table[schema.nmpc_command(3)], flight.thrust(held_50),
                               rtol=1e-12)


def test_derivatives_match_truth(table, flight):
    t = table[schema.TIME].to_numpy()
    inner = (t > 0.1) & (t < t[-1] - 0.1)
    acc = table[schema.ACCELERATION].to_numpy()[inner]
    assert np.abs(acc - flight.acceleration(t[inner])).max() < 2e-3
    wd = table[schema.ANGULAR_ACCELERATION].to_numpy()[inner]
    assert np.abs(wd - flight.omega_dot_b(t[inner])).max() < 5e-3
    ra = table[schema.rotor_accel(3)].to_numpy()[inner]
    assert np.abs(ra - flight.rotor_accel(t[inner])).max() < 0.5        # of ~160 rad/s^2
    d = table.attrs["spinid"]["derivatives"]
    assert d["acc_w"]["from"] == schema.VELOCITY and d["omega_dot_b"]["group_delay_s"] == 0.0


@pytest.mark.parametrize("freq_hz", [2.0, 8.0])
def test_savgol_has_zero_lag_and_stated_bandwidth(freq_hz):
    diff = make_differentiator(0.05, 3, 500.0)
    assert diff.window(500.0) == 25
    t = np.arange(5000) / 500.0
    w = 2 * np.pi * freq_hz
    d = diff.apply(np.sin(w * t)[:, None], 500.0)[:, 0][200:-200]
    tt = t[200:-200]
    # fit d = a cos(wt) + b sin(wt): a lag tau shows up as b = -a tan(w tau)
    a, b = np.linalg.lstsq(np.column_stack([np.cos(w * tt), np.sin(w * tt)]), d, rcond=None)[0]
    assert abs(np.arctan2(-b, a) / w) < 1e-9
    bw = diff.bandwidth_hz(500.0, 1)
    wb = 2 * np.pi * bw
    gain = np.abs(diff.apply(np.sin(wb * t)[:, None], 500.0)[200:-200, 0]).max() / wb
    assert gain == pytest.approx(1 / np.sqrt(2), abs=0.01)


def test_differentiator_window_covers_four_native_periods():
    assert make_differentiator(0.05, 3, 20.0).window(500.0) == 101   # 0.2 s at 500 Hz
    assert SavitzkyGolay(0.07, 3).describe(100.0)["window_s"] == pytest.approx(0.07)


@pytest.mark.parametrize("diff", [SavitzkyGolay(), FiniteDifference()])
def test_differentiator_strategies_per_segment(diff):
    """Each strategy differentiates within gap-free runs (a gap is not differentiated across)
    and its matched smoother passes a slow signal unchanged."""
    t = np.r_[np.arange(1000), np.arange(1200, 2000)] / 500.0
    seg = np.r_[np.zeros(1000, int), np.ones(800, int)]
    x = np.column_stack([np.sin(2.0 * t), t**2])
    d = diff.per_segment(x, t, seg)
    inner = np.r_[20:980, 1020:1780]
    np.testing.assert_allclose(d[inner], np.column_stack([2 * np.cos(2 * t), 2 * t])[inner],
                               atol=1e-4)
    np.testing.assert_allclose(diff.per_segment(x, t, seg, deriv=0)[inner], x[inner],
                               atol=1e-6)
    short = diff.per_segment(x[:2], t[:2], seg[:2])        # shorter than the filter: NaN
    assert np.isnan(short).all()


def test_gap_splits_segments_instead_of_interpolating(tmp_path, flight):
    store = make_typestore()
    msgs = sim_messages(flight, store)
    typ, items = msgs["/spinid/imu"]
    msgs["/spinid/imu"] = (typ, [m for m in items if not 2.0 <= m[0] * 1e-9 < 2.3])
    df = read_log(write_rosbag(tmp_path / "gap", msgs, store))
    meta = df.attrs["spinid"]
    assert sorted(df[schema.SEGMENT].unique()) == [0, 1]
    t = df[schema.TIME].to_numpy()
    assert not ((t > 1.999) & (t < 2.3)).any()
    gap = [g for g in meta["gaps"] if g["signal"] == "angular_rate"]
    assert len(gap) == 1 and gap[0]["duration_s"] == pytest.approx(0.302, abs=1e-9)
    assert [s["rows"] for s in meta["segments"]] == [1000, 1851]
    # derivatives restart in each segment: still accurate next to the gap
    inner = (t > 2.35) & (t < 2.6)
    wd = df[schema.ANGULAR_ACCELERATION].to_numpy()[inner]
    assert np.abs(wd - flight.omega_dot_b(t[inner])).max() < 0.05


def test_rate_override_and_bad_rate(sim_mcap):
    df = read_log(sim_mcap, rate_hz=100)
    assert df.attrs["spinid"]["rate_hz"] == 100.0 and len(df) == 601
    with pytest.raises(LogError, match="--rate must be a number of Hz"):
        read_log(sim_mcap, rate_hz=-5)


def test_metadata_records_sources_and_conversions(table, sim_mcap):
    meta = table.attrs["spinid"]
    files = {s["path"].rsplit("/", 1)[-1] for s in meta["sources"]}
    assert files == {"sim.mcap", "metadata.yaml"}
    assert all(len(s["sha256"]) == 64 for s in meta["sources"])
    vel = meta["signals"]["velocity"]
    assert vel["topic"] == "/spinid/odometry" and vel["frame"] == "body"
    assert any("rotated to world" in c for c in vel["conversions"])
    assert meta["signals"]["angular_rate"]["native_rate_hz"] == pytest.approx(500.0)
    assert meta["signals"]["thrust_cmd"]["interpolation"] == "hold"
    assert meta["rotors"] == 3 and "front" in meta["rotor_order"]


def test_parquet_round_trip_preserves_attrs(table, tmp_path):
    out = write_table(table, tmp_path / "sub" / "flight.parquet")
    back = read_table(out)
    assert back.attrs == table.attrs
    np.testing.assert_array_equal(back.to_numpy(), table.to_numpy())
    assert list(back.columns) == list(table.columns)
    assert not list((tmp_path / "sub").glob("*.tmp"))


@pytest.mark.parametrize("source", ["ingest", "parquet", "concat"])
def test_derived_frames_share_the_metadata_values_instead_of_deep_copying(table, tmp_path,
                                                                            source):
    """pandas deep-copies attrs into every derived frame and column; the table's metadata
    makes that a top-level copy (sharing gaps/segments lists), still independent per key."""
    if source == "parquet":
        table = read_table(write_table(table, tmp_path / "t.parquet"))
    elif source == "concat":
        table = concat_tables([table, table])
    meta = table.attrs["spinid"]
    derived = table[[schema.TIME]].iloc[:10]
    column = table[schema.TIME]
    for other in (derived.attrs["spinid"], column.attrs["spinid"]):
        assert other == meta and other is not meta
        assert other["warnings"] is meta["warnings"]            # shared, not copied
    derived.attrs["spinid"]["warnings"] = ["only the derived frame"]
    assert meta["warnings"] != ["only the derived frame"]


def test_read_table_rejects_foreign_parquet(tmp_path):
    import pandas as pd
    pd.DataFrame({"a": [1.0]}).to_parquet(tmp_path / "x.parquet")
    with pytest.raises(LogError, match="not a spinid flight table"):
        read_table(tmp_path / "x.parquet")
    with pytest.raises(LogError, match="no such file"):
        read_table(tmp_path / "missing.parquet")


def test_concat_keeps_segments_unique(table):
    both = concat_tables([table, table])
    assert len(both) == 2 * len(table)
    assert sorted(both[schema.SEGMENT].unique()) == [0, 1]
    assert [m["table_segments"] for m in both.attrs["spinid"]["logs"]] == [[0], [1]]


def test_slerp_matches_scipy():
    from scipy.spatial.transform import Rotation, Slerp

    from spinid.model.rotations import slerp
    rng = np.random.default_rng(5)
    t_src = np.cumsum(rng.uniform(0.005, 0.02, 200))
    q = Rotation.random(200, random_state=3).as_quat(scalar_first=True)
    q[::3] *= -1                                     # sign flips must not matter
    t = np.sort(rng.uniform(t_src[0], t_src[-1], 1000))
    ours = slerp(t_src, q, t)
    ref = Slerp(t_src, Rotation.from_quat(q, scalar_first=True))(t)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", ours, ref.as_quat(scalar_first=True))),
                               1.0, atol=1e-12)
    assert (np.einsum("ij,ij->i", ours[1:], ours[:-1]) > 0).all()     # sign-continuous
