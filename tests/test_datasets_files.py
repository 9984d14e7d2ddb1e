"""The bundled datasets: manifest, topics, durations, ingest, split, truth files, README."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rosbags.highlevel import AnyReader

from spinid.identify import fit_bench, read_bench_csv
from spinid.logs import schema as S
from spinid.logs.ingest import read_log
from spinid.model.airframe import load_airframe
from spinid.model.yaw_damping import calibrated_yaw_law
from spinid.sim.logwriter import TOPICS
from spinid.sim.trajectories import make_trajectory

ROOT = Path(__file__).resolve().parents[1]
DATASETS = ROOT / "datasets"
RULE = re.compile(r"^\$\(DATASETS\)/(\S+?):[^\n]*\n(?:\t@mkdir[^\n]*\n)?\t([^\n]+)$", re.M)
NAME = re.compile(r"(hover|lemniscate_(?P<v>[0-9.]+)mps)\.(mcap|bag)$")
PROTO = {"I": 1, "II": 2, "III": 3}


def manifest() -> dict[str, str]:
    lines = (DATASETS / "SHA256SUMS").read_text().splitlines()
    return {name: digest for digest, name in (ln.split(maxsplit=1) for ln in lines)}


def rules() -> dict[str, str]:
    """file (relative to datasets/) -> the command of its datasets.mk rule."""
    return dict(RULE.findall((DATASETS / "datasets.mk").read_text()))


def logs() -> list[Path]:
    return sorted(p for p in DATASETS.rglob("*") if p.suffix in (".mcap", ".bag"))


def test_manifest_covers_every_rule_and_matches_the_committed_bytes():
    sums, made = manifest(), rules()
    assert set(sums) == set(made) and len(sums) >= 25
    for name, digest in sums.items():
        path = DATASETS / name
        assert hashlib.sha256(path.read_bytes()).hexdigest() == digest, name
    generated = {str(p.relative_to(DATASETS)) for p in DATASETS.rglob("*") if p.is_file()
                 and p.name not in (
                     "README.md", "SHA256SUMS", "datasets.mk", "make_truth.py")}
    assert generated == set(sums)          # no stray or unlisted file


def test_folder_stays_under_30_mb():
    total = sum(p.stat().st_size for p in DATASETS.rglob("*") if p.is_file())
    assert total <= 30e6


def test_readme_states_the_exact_command_of_every_file():
    readme = (DATASETS / "README.md").read_text()
    for name, cmd in rules().items():
        cmd = (cmd.replace("$(SIMULATE)", "spinid simulate --compress")
               .replace("$(BENCH)", "spinid simulate-bench").replace("$(BIN)/python", "python")
               .replace("$@", f"datasets/{name}")
               .replace("$(@D)", f"datasets/{Path(name).parent}"))
        assert f"| `{name}` |" in readme and f"`{cmd}`" in readme, name


def test_split_prototypes_speeds_and_seeds():
    made = rules()
    seeds = {}
    for name, cmd in made.items():
        m = NAME.search(name)
        if not m:
            continue
        split, proto = Path(name).parts[:2]
        speed = float(m["v"]) if m["v"] else 0.0
        seed = int(re.search(r"--seed (\d+)", cmd)[1])
        assert seed == 100 * PROTO[proto] + round(10 * speed), name
        assert f"--airframe {proto} " in cmd
        seeds.setdefault(split, {}).setdefault(proto, set()).add((speed, seed))
    for proto in PROTO:
        fit, held = seeds["fit"][proto], seeds["heldout"][proto]
        assert {s for s, _ in fit} == {0.0, 2.0, 3.0, 4.0, 5.0}     # hover + 2-5 m/s
        assert held and not ({s for s, _ in held} & {s for s, _ in fit})   # other speeds
        assert not ({k for _, k in held} & {k for _, k in fit})           # other seeds
    assert seeds["ros1"]["II"] <= seeds["fit"]["II"]        # the bag set repeats fit flights


@pytest.mark.parametrize("path", logs(), ids=lambda p: str(p.relative_to(DATASETS)))
def test_log_has_profile_topics_and_expected_duration(path):
    m = NAME.search(path.name)
    speed = float(m["v"]) if m["v"] else None
    expected = 20.0 if speed is None else max(2.0, speed) + 4.0
    with AnyReader([path]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        duration = (reader.end_time - reader.start_time) / 1e9
    assert set(counts) == {topic for topic, _ in TOPICS.values()}
    assert duration == pytest.approx(expected, abs=0.02)
    assert counts["/spinid/imu"] == pytest.approx(500 * expected, abs=2)
    assert counts["/spinid/odometry"] == pytest.approx(100 * expected, abs=2)


def test_every_log_ingests_to_a_canonical_table_flying_its_labelled_reference():
    for path in logs():
        table = read_log(path)
        speed = NAME.search(path.name)["v"]
        assert table.attrs["spinid"]["profile"] == "spinid-sim", path
        assert not table[list(S.ANGULAR_RATE)].isna().any().any()
        v = np.linalg.norm(table[["vel_w_x_mps", "vel_w_y_mps", "vel_w_z_mps"]], axis=1)
        if speed is None:
            assert v.max() < 0.3, path                                   # hover
            assert table[S.ANGULAR_RATE[2]].abs().mean() > 3.0           # passive spin
            continue
        # the file name is the reference's peak speed: the logged reference is the generator's
        ref = table[["ref_vel_w_x_mps", "ref_vel_w_y_mps", "ref_vel_w_z_mps"]].to_numpy()
        truth = make_trajectory("lemniscate", float(speed)).sample(table[S.TIME].to_numpy())
        np.testing.assert_allclose(ref, truth.velocity, atol=2e-3, err_msg=str(path))  # 100 Hz ref
        ref_peak = np.linalg.norm(ref, axis=1).max()
        assert ref_peak <= float(speed) + 2e-3
        assert v.max() == pytest.approx(ref_peak, rel=0.05), path       # flown as referenced


def test_ros1_bags_hold_the_same_flights_as_their_mcap_twins():
    for bag in sorted((DATASETS / "ros1").rglob("*.bag")):
        twin = DATASETS / "fit" / bag.parent.name / bag.with_suffix(".mcap").name
        pd.testing.assert_frame_equal(read_log(bag), read_log(twin), check_like=True)


@pytest.mark.parametrize("proto", list(PROTO))
def test_truth_file_is_the_flown_airframe_with_the_calibrated_yaw_law(proto):
    truth = load_airframe(DATASETS / "truth" / f"prototype_{proto}.toml")
    base = load_airframe(proto)
    assert truth.alpha == base.alpha and truth.mass_kg == base.mass_kg
    np.testing.assert_array_equal(truth.rotor_positions_m, base.rotor_positions_m)
    law = calibrated_yaw_law().law
    a, ii = truth.aero, load_airframe("II").aero
    assert a.residual_rate[2, 2] == pytest.approx(law.b_n_m_s)
    np.testing.assert_array_equal(a.residual_bias[2], 0.0)
    np.testing.assert_array_equal(a.residual_velocity[:2], ii.residual_velocity[:2])
    np.testing.assert_array_equal(a.drag_over_mass, ii.drag_over_mass)


def test_bench_csvs_give_the_truth_k_t_and_kappa():
    truth = load_airframe(DATASETS / "truth" / "prototype_II.toml")
    for path in sorted((DATASETS / "bench").glob("rotor_*.csv")):
        res = fit_bench(read_bench_csv(path))
        assert res.thrust_coefficient_n_s2 == pytest.approx(truth.thrust_coefficient_n_s2,
                                                            rel=5e-3)
        assert res.torque_coefficient_m == pytest.approx(truth.torque_coefficient_m, rel=1e-2)
