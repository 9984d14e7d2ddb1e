"""The behaviours that bound the memory of a long log through ingest and fit, tested
functionally (the memory itself is measured in ``benchmarks/bench_fit_hour.py``): block-wise
evaluation equals whole-stack evaluation exactly, decoded batches are kept once, ingest lets
go of the raw fields, and the fit's arrays are read-only views of a single table."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from test_logs_synth import sim_bag

import spinid.logs.sources.base as source_base
from spinid.identify.data import FlightData
from spinid.logs import read_log
from spinid.logs.derivatives import SavitzkyGolay
from spinid.logs.ingest import load_streams
from spinid.logs.resolve import choose_plan
from spinid.logs.sources import open_source
from spinid.logs.sources.base import TopicDecoder
from spinid.model.rotations import quat_to_rotmat, rotate_body_to_world, rotate_world_to_body
from spinid.model.rowblocks import BLOCK_ROWS, map_rows


def test_block_wise_rotation_equals_whole_stack_for_any_memory_layout():
    rng = np.random.default_rng(3)
    n = 2 * BLOCK_ROWS + 123
    q, v = rng.normal(size=(n, 4)), rng.normal(size=(n, 3))
    whole = np.einsum("...ji,...j->...i", quat_to_rotmat(q), v)
    assert np.array_equal(rotate_world_to_body(q, v), whole)
    # column views of a table are strided (Fortran-ordered): same bits
    table = np.vstack([q.T, v.T])                  # (columns, rows), as a DataFrame block
    assert np.array_equal(rotate_world_to_body(table[:4].T, table[4:].T), whole)
    assert np.array_equal(rotate_body_to_world(q, v),
                          np.einsum("...ij,...j->...i", quat_to_rotmat(q), v))
    assert rotate_body_to_world(q[0], v[:5]).shape == (5, 3)     # broadcasting kept
    assert rotate_world_to_body(q[:0], v[:0]).shape == (0, 3)


def test_map_rows_blocks_equal_one_call_and_pass_none_through():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=50)

    def f(x, y, z):
        assert z is None
        return np.sin(x) * y[:, None] + x ** 2

    assert np.array_equal(map_rows(f, a, b, None, block=7), f(a, b, None))
    assert map_rows(f, a[:0], b[:0], None).shape == (0, 3)


def _decoded(capacity, lengths, monkeypatch):
    """A topic decoder fed messages whose ``data`` sequence has the given lengths, through
    the library-object path in batches of 4."""
    monkeypatch.setattr(source_base, "CHUNK", 4)
    dec = TopicDecoder(None, "/t", "x/msg/Seq", ["data"], None, lambda raw: raw, capacity)
    for i, k in enumerate(lengths):
        dec.add(SimpleNamespace(data=[i + 0.5 * j for j in range(k)]), 1000 + i)
    return dec.finish()


@pytest.mark.parametrize("capacity_extra", [0, -3])   # exact count; fewer than delivered
def test_preallocated_topic_decoding_equals_batch_concatenation(monkeypatch, capacity_extra):
    lengths = [2] * 9 + [3] * 5 + [1] * 6       # a longer sequence arrives mid-log
    plain = _decoded(None, lengths, monkeypatch)
    filled = _decoded(len(lengths) + capacity_extra, lengths, monkeypatch)
    assert np.array_equal(filled.log_ns, plain.log_ns)
    assert np.array_equal(filled.fields["data"], plain.fields["data"], equal_nan=True)
    assert plain.fields["data"].shape == (20, 3)
    steady = _decoded(12, [2] * 12, monkeypatch)      # one width: written in place
    assert np.array_equal(steady.fields["data"][:, 1], np.arange(12) + 0.5)


def test_ingest_releases_raw_fields_and_keeps_the_same_streams(tmp_path):
    bag = sim_bag(tmp_path)
    streams = {}
    for release in (False, True):
        src = open_source(bag)
        try:
            plan = choose_plan(src, None, None)
            streams[release], _warns, data = load_streams(src, plan, release=release)
        finally:
            src.close()
        used = {ch.topic for ch in plan.chosen.values()}
        assert all(bool(data[t].fields) != release for t in used)
        assert all(data[t].log_ns is not None for t in used)        # receive times kept
    assert streams[True].keys() == streams[False].keys()
    for k, s in streams[True].items():
        assert np.array_equal(s.t_ns, streams[False][k].t_ns)
        assert np.array_equal(s.values, streams[False][k].values, equal_nan=True)


def test_flight_data_of_one_table_is_read_only_views_of_its_columns(tmp_path):
    tab = read_log(sim_bag(tmp_path))
    one = FlightData.from_tables(tab, 3)
    omega = tab[["omega_b_x_radps", "omega_b_y_radps", "omega_b_z_radps"]].to_numpy()
    assert np.shares_memory(one.omega, omega) and np.array_equal(one.omega, omega)
    two = FlightData.from_tables([tab, tab], 3)
    assert np.array_equal(two.omega, np.vstack([omega, omega]))
    for data in (one, two):
        for name in ("t", "q", "omega", "v_body", "rotor_speed"):
            with pytest.raises(ValueError, match="read-only"):
                getattr(data, name)[0] = 0.0


def test_in_place_smoothing_equals_smoothing_a_copy():
    rng = np.random.default_rng(5)
    t = np.arange(600) / 200.0
    seg = np.repeat([0, 1, 2], [250, 5, 345])                 # one run too short to filter
    x = rng.normal(size=(600, 4))
    x[300:310, 1] = np.nan                                     # a non-finite run
    sg = SavitzkyGolay(0.05, 3)
    for deriv in (0, 1):
        copy = sg.per_segment(x, t, seg, deriv)
        own = x.copy()
        same = sg.per_segment(own, t, seg, deriv, overwrite=True)
        assert same is own
        assert np.array_equal(same, copy, equal_nan=True)


def test_table_written_in_row_groups_and_read_by_column_is_unchanged(tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    import spinid.logs.table as table_io

    tab = read_log(sim_bag(tmp_path))
    tab.loc[5:9, "pos_w_x_m"] = np.nan                    # missing values survive
    monkeypatch.setattr(table_io, "WRITE_ROWS", 1000)
    path = table_io.write_table(tab, tmp_path / "t.parquet")
    assert pq.ParquetFile(path).num_row_groups == -(-len(tab) // 1000) > 1
    back = table_io.read_table(path)        # read column by column into one float block
    assert back.equals(tab) and list(back.dtypes) == list(tab.dtypes)
    assert back.equals(pq.read_table(path).to_pandas())
    assert np.isnan(back["pos_w_x_m"].to_numpy()[5:10]).all()
    assert back.attrs["spinid"] == tab.attrs["spinid"]
