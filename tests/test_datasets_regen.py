"""Byte-for-byte regeneration of bundled dataset files from their datasets.mk commands."""

from __future__ import annotations

import hashlib
import importlib.util
import shlex
from pathlib import Path

import pytest
from test_datasets_files import DATASETS, manifest, rules

from spinid.cli import main

_spec = importlib.util.spec_from_file_location("make_truth", DATASETS / "make_truth.py")
make_truth = importlib.util.module_from_spec(_spec)   # datasets/make_truth.py
_spec.loader.exec_module(make_truth)


def _argv(command: str, out: Path) -> list[str]:
    """The spinid argv of a datasets.mk recipe, writing to ``out``."""
    words = shlex.split(command.replace("$@", str(out)))
    head = {"$(SIMULATE)": ["simulate", "--compress"], "$(BENCH)": ["simulate-bench"]}
    return head[words[0]] + words[1:]


@pytest.mark.parametrize("name", ["bench/rotor_2.csv", "fit/II/lemniscate_2mps.mcap",
                                  "ros1/II/lemniscate_3mps.bag"])
def test_regenerated_file_has_the_committed_sha256(tmp_path, name, capsys):
    out = tmp_path / Path(name).name
    assert main(_argv(rules()[name], out)) == 0
    capsys.readouterr()
    assert hashlib.sha256(out.read_bytes()).hexdigest() == manifest()[name]


def test_regenerated_truth_file_has_the_committed_sha256(tmp_path):
    assert rules()["truth/prototype_III.toml"].endswith("make_truth.py $(@D) III")
    make_truth.main([str(tmp_path), "III"])
    digest = hashlib.sha256((tmp_path / "prototype_III.toml").read_bytes()).hexdigest()
    assert digest == manifest()["truth/prototype_III.toml"]


def test_a_different_seed_gives_different_bytes(tmp_path, capsys):
    cmd = rules()["bench/rotor_2.csv"].replace("--seed 902", "--seed 903")
    out = tmp_path / "b.csv"
    assert main(_argv(cmd, out)) == 0
    capsys.readouterr()
    assert hashlib.sha256(out.read_bytes()).hexdigest() != manifest()["bench/rotor_2.csv"]
