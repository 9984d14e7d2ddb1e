"""Regeneration of bundled dataset files from their datasets.mk commands, on any platform.

The committed bytes are reproducible only on the platform that made them (compiler, libm,
BLAS change the last bits of a closed-loop trajectory; ``make datasets-check`` is the
byte-for-byte check there). These tests regenerate files into a temporary directory and compare
what they *contain*, decoded by the real readers: the same topics, message counts, stamps and
strings exactly, and every number within a stated tolerance:

* logs: every decoded numeric message field within ``LOG_RTOL`` of that field's largest
  magnitude in the committed file (two x86-64 machines differ by ~2e-13 relative; a different
  seed differs by ~1e-2, see the last test);
* bench CSV: values are printed with 5 significant digits, so within ``CSV_RTOL`` (one unit of
  the last printed digit either side of a rounding boundary);
* truth TOML: every number within ``TOML_RTOL`` relative.

Run-twice determinism (same machine, byte-identical) is tested here for the CSV and in
``tests/test_sim_logs.py`` for every log format.
"""

from __future__ import annotations

import hashlib
import importlib.util
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rosbags.highlevel import AnyReader
from test_datasets_files import DATASETS, rules

from spinid.cli import main
from spinid.logs.typestore import make_typestore

_spec = importlib.util.spec_from_file_location("make_truth", DATASETS / "make_truth.py")
make_truth = importlib.util.module_from_spec(_spec)   # datasets/make_truth.py
_spec.loader.exec_module(make_truth)

LOG_RTOL = 1e-8
CSV_RTOL = 1e-4
TOML_RTOL = 1e-9


def _argv(command: str, out: Path) -> list[str]:
    """The spinid argv of a datasets.mk recipe, writing to ``out``."""
    words = shlex.split(command.replace("$@", str(out)))
    head = {"$(SIMULATE)": ["simulate", "--compress"], "$(BENCH)": ["simulate-bench"]}
    return head[words[0]] + words[1:]


def _regenerate(name: str, out: Path, capsys, command: str | None = None) -> Path:
    assert main(_argv(command or rules()[name], out)) == 0
    capsys.readouterr()
    return out


def _fields(obj, numbers: list[float], strings: list[str]) -> None:
    """Append every numeric and string field of a decoded message, depth first."""
    if isinstance(obj, str):
        strings.append(obj)
    elif isinstance(obj, (bool, int, float, np.integer, np.floating)):
        numbers.append(float(obj))
    elif isinstance(obj, np.ndarray):
        numbers.extend(np.asarray(obj, dtype=float).ravel().tolist())
    elif isinstance(obj, (list, tuple)):
        for item in obj:
            _fields(item, numbers, strings)
    else:
        for key in obj.__dataclass_fields__:
            if key != "__msgtype__":
                _fields(getattr(obj, key), numbers, strings)


def decoded_log(path: Path) -> dict[str, tuple[str, np.ndarray, np.ndarray, list]]:
    """``topic -> (msgtype, log stamps [ns], numeric fields (n, k), string fields)``."""
    rows: dict[str, tuple[str, list, list, list]] = {}
    with AnyReader([path], default_typestore=make_typestore(ros1=path.suffix == ".bag")) as r:
        for conn, stamp, raw in r.messages():
            numbers, strings = [], []
            _fields(r.deserialize(raw, conn.msgtype), numbers, strings)
            msgtype, stamps, nums, strs = rows.setdefault(conn.topic, (conn.msgtype, [], [], []))
            stamps.append(stamp)
            nums.append(numbers)
            strs.append(strings)
    return {topic: (msgtype, np.asarray(stamps, dtype=np.int64), np.asarray(nums), strs)
            for topic, (msgtype, stamps, nums, strs) in rows.items()}


def assert_same_log_content(made: Path, committed: Path, rtol: float = LOG_RTOL) -> None:
    """Same topics, types, counts, stamps and strings; numbers within ``rtol`` of each field's
    largest magnitude in ``committed``."""
    a, b = decoded_log(made), decoded_log(committed)
    assert sorted(a) == sorted(b)
    for topic, (msgtype, stamps, numbers, strings) in b.items():
        got_type, got_stamps, got_numbers, got_strings = a[topic]
        assert got_type == msgtype, topic
        np.testing.assert_array_equal(got_stamps, stamps, err_msg=topic)
        assert got_strings == strings, topic
        assert got_numbers.shape == numbers.shape, topic
        scale = np.maximum(np.abs(numbers).max(axis=0), 1e-12)
        worst = (np.abs(got_numbers - numbers) / scale).max()
        assert worst <= rtol, f"{topic}: a field differs by {worst:.3g} of its range"


@pytest.mark.parametrize("name", ["fit/II/lemniscate_2mps.mcap", "ros1/II/lemniscate_3mps.bag"])
def test_regenerated_log_has_the_committed_content(tmp_path, name, capsys):
    made = _regenerate(name, tmp_path / Path(name).name, capsys)
    assert_same_log_content(made, DATASETS / name)


def _bench(path: Path) -> tuple[list[str], pd.DataFrame]:
    lines = path.read_text().splitlines()
    return [ln for ln in lines if ln.startswith("#")], pd.read_csv(path, comment="#")


def test_regenerated_bench_csv_has_the_committed_content_and_is_deterministic(tmp_path, capsys):
    name = "bench/rotor_2.csv"
    made = _regenerate(name, tmp_path / "a.csv", capsys)
    (head, got), (want_head, want) = _bench(made), _bench(DATASETS / name)
    assert head == want_head and list(got.columns) == list(want.columns)
    np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), rtol=CSV_RTOL, atol=0)
    again = _regenerate(name, tmp_path / "b.csv", capsys)
    assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(
        made.read_bytes()).digest()                               # same machine: same bytes


def _assert_same_document(got, want, where: str = "") -> None:
    """Same keys, strings and booleans; numbers within ``TOML_RTOL``."""
    if isinstance(want, dict):
        assert sorted(got) == sorted(want), where
        for key in want:
            _assert_same_document(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_same_document(g, w, f"{where}[{i}]")
    elif isinstance(want, (int, float)) and not isinstance(want, bool):
        assert got == pytest.approx(want, rel=TOML_RTOL, abs=1e-15), where
    else:
        assert got == want, where


def test_regenerated_truth_file_has_the_committed_content(tmp_path):
    assert rules()["truth/prototype_III.toml"].endswith("make_truth.py $(@D) III")
    make_truth.main([str(tmp_path), "III"])
    made = (tmp_path / "prototype_III.toml").read_text()
    committed = (DATASETS / "truth/prototype_III.toml").read_text()
    header = [ln for ln in committed.splitlines() if ln.startswith("#")]
    assert [ln for ln in made.splitlines() if ln.startswith("#")] == header
    _assert_same_document(tomllib.loads(made), tomllib.loads(committed))


def test_a_different_seed_gives_content_beyond_the_tolerance(tmp_path, capsys):
    name = "fit/II/lemniscate_2mps.mcap"
    other = _regenerate(name, tmp_path / "other.mcap", capsys,
                        rules()[name].replace("--seed 220", "--seed 221"))
    with pytest.raises(AssertionError, match="differs by"):
        assert_same_log_content(other, DATASETS / name)
    got, want = _bench(_regenerate("bench/rotor_2.csv", tmp_path / "b.csv", capsys,
                                   rules()["bench/rotor_2.csv"].replace("902", "903")))[1], \
        _bench(DATASETS / "bench/rotor_2.csv")[1]
    assert not np.allclose(got.to_numpy(), want.to_numpy(), rtol=CSV_RTOL, atol=0)
