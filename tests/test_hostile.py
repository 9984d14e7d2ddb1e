"""Hostile situations an unlucky user meets (issue 12), beyond malformed files.

Every case asserts the same five things: no traceback; a non-zero exit with exactly one
line on stderr (matching the expected cause); every file in the working directory, inputs
included, byte-for-byte unchanged; no new file (no partial output, no temporary file); and
no process left behind. Cases run in-process through :func:`spinid.cli.main` (the same
error handling as the console script) unless the real process boundary matters: signals,
a closed or full stdout and a file-size limit run the installed ``spinid`` in a subprocess.

The case table of the issue's closing note is :data:`CASES` (id, item of the issue, argv).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
import pytest

from spinid.cli import main
from spinid.limits import ENV as MEMORY_ENV
from spinid.model.airframe import PROTOTYPE_DIR

ROOT = Path(__file__).resolve().parents[1]
DATASETS = ROOT / "datasets"
UNCERTAINTY = ROOT / "spinid" / "data" / "uncertainty" / "prototypes_I_II_III.toml"
PAPER_TABLE = ROOT / "spinid" / "data" / "reference" / "prototype_selection_paper.csv"
SPINID = Path(sys.executable).with_name("spinid")
LONG = "x" * 300 + ".parquet"
PARAMS = """[aero]
drag_over_mass_per_s = [0.307, 0.325, 0.145]
residual_bias_n_m = [-0.023, 0.012, 0.036]
residual_velocity_n_s = [[-0.005, -0.0135, -0.0008], [0.0148, 0.0002, 0.001],
                         [-0.014, -0.003, 0.002]]
residual_rate_n_m_s = [[-0.0008, -0.0073, 0.0032], [-0.0047, 0.0013, -0.001],
                       [0.0036, 0.003, -0.0013]]
"""


@dataclass(frozen=True)
class Case:
    """One hostile situation: ``argv`` of ``spinid`` in the prepared working directory."""

    id: str
    item: int
    argv: tuple[str, ...]
    message: str                 #: regex the single stderr line must match
    run: str = "inproc"          #: inproc, subprocess, closed-stdout, full-stdout, fsize,
    rc: int = 2                  #: SIGTERM, SIGINT, SIGKILL (one worker)
    issue: int = 12              #: the issue whose item it is (12, or 25 "Trust no input")
    env: tuple[tuple[str, str], ...] = ()   #: environment variables set for the case


def C(id_: str, item: int, argv: str, message: str, **kw) -> Case:
    return Case(id_, item, tuple(argv.split()), message, **kw)


def C25(id_: str, item: int, argv: str, message: str, **kw) -> Case:
    return C(id_, item, argv, message, issue=25, **kw)


SWEEP = "sweep-alpha --alpha 0.5,0.65 --speeds 2 --jobs 2 -o s.csv --no-gates --no-progress"
CASES = [
    # 1. an output resolving to an input (path, symlink, hard link, inside a bag directory)
    C("fit-report-over-log", 1, "fit logs a.mcap h.mcap --airframe II -o p2.toml --report a.mcap",
      r"--report a\.mcap: would overwrite the input log a\.mcap"),
    C("validate-o-over-params", 1, "validate held-out h.mcap --airframe II --params p.toml "
      "-o p.toml", r"-o p\.toml: would overwrite the input --params p\.toml"),
    C("validate-report-over-log", 1, "validate held-out h.mcap --airframe II --params p.toml "
      "--report h.mcap", r"--report h\.mcap: would overwrite the input log"),
    C("fit-o-over-airframe", 1, "fit logs a.mcap --airframe af.toml -o af.toml",
      r"-o af\.toml: would overwrite the input --airframe af\.toml"),
    C("simulate-o-over-params", 1, "simulate --airframe II --params p.toml -o p.toml",
      r"would overwrite the input --params"),
    C("sweep-o-over-airframe", 1, "sweep-alpha --airframe af.toml -o af.toml",
      r"would overwrite the input --airframe"),
    C("fov-report-over-trajectory", 1, "fov --airframe II --trajectory t.csv --report t.csv",
      r"--report t\.csv: would overwrite the input --trajectory"),
    C("ingest-o-symlink-to-log", 1, "ingest a.mcap -o link.mcap",
      r"-o link\.mcap: would overwrite the input log a\.mcap"),
    C("ingest-o-hardlink-of-log", 1, "ingest a.mcap -o hard.parquet",
      r"-o hard\.parquet: would overwrite the input log a\.mcap"),
    C("ingest-o-inside-bag-dir", 1, "ingest bag -o bag/metadata.yaml",
      r"would overwrite the input log bag"),
    C("ingest-o-over-topics", 1, "ingest a.mcap --topics topics.toml -o topics.toml",
      r"would overwrite the input --topics"),
    C("fit-o-equals-report", 1, "fit logs a.mcap --airframe II -o out.toml --report out.toml",
      r"--report out\.toml: is also the -o output"),
    C("bench-o-over-airframe", 1, "simulate-bench --airframe af.toml -o af.toml",
      r"would overwrite the input --airframe"),
    C("calibrate-history-over-airframe", 1, "calibrate-uncertainty --airframe af.toml -o c.toml "
      "--history-csv af.toml", r"--history-csv af\.toml: would overwrite the input --airframe"),
    C("coverage-report-over-run", 1, "coverage run.ply --report run.ply",
      r"would overwrite the input run run\.ply"),
    C("metrics-o-over-log", 1, "metrics a.mcap --airframe II -o a.mcap",
      r"would overwrite the input log a\.mcap"),
    C("validate-o-symlink-to-params", 1, "validate held-out h.mcap --airframe II --params "
      "p.toml -o plink.toml", r"would overwrite the input --params p\.toml"),
    C("sweep-o-over-profile", 1, "sweep-alpha --uncertainty prof.toml -o prof.toml",
      r"would overwrite the input --uncertainty"),
    # 5. duplicate inputs: refused (same path, another spelling, a link, identical bytes)
    C("fit-same-log-twice", 5, "fit logs a.mcap a.mcap --airframe II -o q.toml",
      r"log a\.mcap is given twice"),
    C("fit-byte-identical-copy", 5, "fit logs a.mcap copy.mcap --airframe II -o q.toml",
      r"log copy\.mcap has the same content as a\.mcap \(SHA-256"),
    C("validate-same-log-respelled", 5, "validate held-out h.mcap ./h.mcap --airframe II "
      "--params p.toml", r"log h\.mcap is given twice"),
    C("ingest-log-and-its-symlink", 5, "ingest a.mcap link.mcap -o x.parquet",
      r"log link\.mcap is given twice"),
    C("motor-same-log-twice", 5, "fit motor a.mcap a.mcap --airframe II", r"given twice"),
    # 2. bounds before allocation
    C("simulate-duration-1e6", 2, "simulate --airframe II --trajectory hover --duration 1e6",
      r"a 1e\+06 s hover flight needs about .* GiB of memory, over the .* GiB limit; use a "
      r"shorter --duration"),
    C("simulate-speed-0.01", 2, "simulate --airframe II --speed 0.01",
      r"lemniscate flight at 0\.01 m/s needs about .* higher --speed"),
    C("ingest-rate-1e7", 2, "ingest a.mcap -o x.parquet --rate 1e7",
      r"--rate must be a number of Hz in \(0, 100000\] \(got 1e\+07\)"),
    C("ingest-table-over-memory-limit", 2, "--max-memory 0.01 ingest a.mcap -o x.parquet "
      "--rate 50000", r"a\.mcap: the table at 50000 Hz needs about .* a lower --rate"),
    C("fov-ray-step-0.001", 2, "fov --airframe II --obstacle paper --ray-step 0.001",
      r"--ray-step \[deg\] must lie in \[0\.25, 30\]"),
    C("bench-steps-1e9", 2, "simulate-bench --airframe II --steps 1000000000 -o b.csv",
      r"--steps must lie in \[2, 10000\]"),
    C("sweep-speed-0.01", 2, "sweep-alpha --alpha 0.5 --speeds 0.01 -o s.csv",
      r"sweep runs of up to .* s on .* worker\(s\) needs about"),
    C("sweep-seeds-1e5", 2, "sweep-alpha --alpha 0.5 --speeds 2 --seeds 100000 -o s.csv",
      r"--seeds must lie in \[1, 1000\]"),
    C("max-memory-zero", 2, "--max-memory 0 simulate --airframe II",
      r"--max-memory must be a positive number of GiB"),
    C("simulate-duration-inf", 2, "simulate --airframe II --duration inf",
      r"duration must be a positive number of seconds"),
    # 4. OS errors: one line naming the path and the cause
    C("output-in-read-only-dir", 4, "ingest a.mcap -o RO/x.parquet",
      r"x\.parquet: cannot write \((Permission denied|Read-only file system)\)"),
    C("output-is-a-directory", 4, "ingest a.mcap -o bag2", r"-o bag2: is a directory"),
    C("output-name-over-255-bytes", 4, f"ingest a.mcap -o {LONG}",
      r"cannot write \(File name too long: 308 bytes, the limit is 255\)"),
    C("output-parent-is-a-file", 4, "ingest a.mcap -o p.toml/x.parquet",
      r"p\.toml.*: (cannot write \()?(Not a directory|File exists)"),
    C("output-is-a-device", 4, "simulate-bench --airframe II -o /dev/null",
      r"-o /dev/null: is not a regular file"),
    C("stdout-closed", 4, "airframe show II", r"stdout: is closed", run="closed-stdout"),
    C("stdout-full", 4, "airframe show II", r"stdout: No space left on device",
      run="full-stdout"),
    C("file-size-limit", 4, "ingest a.mcap -o big.parquet",
      r"big\.parquet: cannot write \(File too large\)", run="fsize"),
    # 6. params files: physical bounds and finiteness, errors naming the params file
    C("validate-params-1e300", 6, "validate held-out h.mcap --airframe II --params big.toml "
      "-o v.csv", r"big\.toml: aero\.drag_over_mass_per_s has 1e\+300, outside the physical"),
    C("simulate-params-negative-drag", 6, "simulate --airframe II --params neg.toml",
      r"neg\.toml: aero\.drag_over_mass_per_s has -50"),
    C("params-nan", 6, "airframe show II --params nan.toml",
      r"nan\.toml: aero\.residual_bias_n_m contains NaN or Inf"),
    C("params-without-aero", 6, "validate held-out h.mcap --airframe II --params af2.toml",
      r"af2\.toml: has no \[aero\] table"),
    C("simulate-diverges", 6, "simulate --airframe tiny.toml --trajectory hover --duration 2",
      r"the flight diverged after .* no log written\. Pass --keep-diverged", rc=3),
    # 7. the small ones
    C("ingest-rate-0", 7, "ingest a.mcap -o x.parquet --rate 0",
      r"--rate must be a number of Hz in \(0, 100000\] \(got 0\)"),
    C("disturbance-at-nan", 7, "simulate --airframe II --disturbance gust --disturbance-at nan",
      r"--disturbance-at must be a finite time >= 0 s \(got nan\)"),
    C("bench-dev-null", 7, "fit bench /dev/null", r"/dev/null: not a regular file"),
    C("bench-empty-file", 7, "fit bench empty.csv", r"empty\.csv: empty file"),
    # issue 25 item 1: a compile cache another user can write is refused before any load
    C25("simulate-world-writable-cache", 1, "simulate --airframe II --trajectory hover "
        "--duration 3 -o x.mcap", r"compile cache shared: writable by others \(mode 0777\); "
        r"set SPINID_CACHE_DIR to a directory of your own",
        env=(("SPINID_CACHE_DIR", "shared"),), run="subprocess"),
    C25("simulate-cache-below-writable-dir", 1, "simulate --airframe II --trajectory hover "
        "--duration 3 -o x.mcap", r"compile cache shared/c \(above it: .*/shared\): writable "
        r"by others \(mode 0777\)",
        env=(("SPINID_CACHE_DIR", "shared/c"),), run="subprocess"),
    # issue 25 item 2: inputs outside the guard (a regressor library, NAME=PATH airframes)
    C25("fit-o-over-regressors", 2, "fit logs a.mcap --airframe II --regressors R.toml -o R.toml",
        r"-o R\.toml: would overwrite the input --regressors R\.toml"),
    C25("fit-report-over-regressors", 2, "fit logs a.mcap --airframe II --regressors R.toml "
        "-o q.toml --report R.toml", r"--report R\.toml: would overwrite the input --regressors"),
    C25("validate-o-over-regressors", 2, "validate held-out h.mcap --airframe II --params p.toml "
        "--regressors R.toml -o R.toml", r"-o R\.toml: would overwrite the input --regressors"),
    C25("calibrate-o-over-airframe-file", 2, "calibrate-uncertainty --measured m.csv --prototype "
        "II --airframe-file II=af.toml -o af.toml",
        r"-o af\.toml: would overwrite the input --airframe-file af\.toml"),
    C25("calibrate-history-over-airframe-file", 2, "calibrate-uncertainty --measured m.csv "
        "--prototype II --airframe-file II=af.toml -o c.toml --history-csv af.toml",
        r"--history-csv af\.toml: would overwrite the input --airframe-file af\.toml"),
    C25("screen-points-csv-over-airframe", 2, "screen-mechanisms --airframe af.toml -o s.csv "
        "--points-csv af.toml", r"--points-csv af\.toml: would overwrite the input --airframe"),
    C25("calibrate-o-over-measured", 2, "calibrate-uncertainty --measured m.csv --prototype II "
        "-o m.csv", r"-o m\.csv: would overwrite the input --measured m\.csv"),
    # issue 25 item 3: silently wrong data, now refused naming the file
    C25("fit-log-and-its-own-table", 3, "fit logs a.mcap a.parquet --airframe II -o q.toml",
        r"log a\.mcap is the source of the table a\.parquet \(its recorded SHA-256\)"),
    C25("fit-two-tables-of-one-log", 3, "fit logs a.parquet a250.parquet --airframe II -o q.toml",
        r"log a250\.parquet and a\.parquet hold the same flight \(.*lemniscate_2mps\.mcap, "
        r"SHA-256"),
    C25("validate-log-and-its-table", 3, "validate held-out a.parquet a.mcap --airframe II "
        "--params p.toml", r"log a\.mcap is the source of the table a\.parquet"),
    C25("fit-shuffled-table", 3, "fit logs h.mcap shuffled.parquet --airframe II -o q.toml",
        r"shuffled\.parquet: 't_s' does not increase at row \d+ .* rows shuffled or "
        r"time-reversed"),
    C25("fit-time-reversed-table", 3, "fit logs h.mcap reversed.parquet --airframe II -o q.toml",
        r"reversed\.parquet: 't_s' does not increase at row 1 \(5\.99 s then 5\.988 s\)"),
    C25("fit-empty-table", 3, "fit logs h.mcap empty.parquet --airframe II -o q.toml",
        r"empty\.parquet: has 0 row\(s\); a flight table needs at least 2 samples"),
    C25("fit-one-row-table", 3, "fit logs h.mcap one.parquet --airframe II -o q.toml",
        r"one\.parquet: has 1 row\(s\)"),
    C25("fit-time-int64-ms", 3, "fit logs ms.parquet --airframe II -o q.toml",
        r"ms\.parquet: 't_s' is stored as int64; the canonical time is float seconds"),
    C25("fit-time-float-ms", 3, "fit logs msf.parquet --airframe II -o q.toml",
        r"msf\.parquet: 't_s' steps by 2 \(median\) but the table's rate is 500 Hz "
        r"\(0\.002 s\): 't_s' is not in seconds"),
    C25("fit-table-without-usable-sample", 3, "fit logs h.mcap nanq.parquet --airframe II "
        "-o q.toml", r"nanq\.parquet: no usable sample \(finite attitude"),
    C25("validate-table-without-usable-sample", 3, "validate held-out h.mcap nanq.parquet "
        "--airframe II --params p.toml", r"nanq\.parquet: no usable sample"),
    C25("calibrate-duplicate-prototype-rows", 3, "calibrate-uncertainty --measured m_dup.csv "
        "--prototype II -o c.toml", r"m_dup\.csv: prototype 'II' has 2 lemniscate rows; keep one"),
    C25("calibrate-alpha-nan", 3, "calibrate-uncertainty --measured m_nan.csv --prototype II "
        "-o c.toml", r"m_nan\.csv: row 'II', column 'alpha': must be a number in \(0, 1\) "
        r"\(got nan\)"),
    # issue 25 item 4: user regressor libraries bounded before allocating
    C25("library-10000-terms", 4, "fit logs a.mcap --airframe II --regressors R10k.toml "
        "-o q.toml", r"R10k\.toml: 10024 terms \(10000 \[\[terms\]\] \+ 24 of the base\), "
        r"more than 64; use fewer terms"),
    C25("library-200-terms", 4, "fit logs a.mcap --airframe II --regressors R200.toml -o q.toml",
        r"R200\.toml: 224 terms .* more than 64"),
    C25("library-over-max-memory", 4, "--max-memory 0.008 fit logs a.mcap --airframe II "
        "--regressors R.toml -o q.toml", r"the regressor library R\.toml \(25 terms on \d+ "
        r"samples\) needs about .* GiB of memory, over the 0\.008 GiB limit; use fewer terms"),
    C25("params-library-1e9-rotors", 4, "validate held-out h.mcap --airframe II --params "
        "rot.toml", r"rot\.toml: \[aero_model\]: n_rotors must be an integer in \[1, 16\] "
        r"\(got 1000000000\.0\)"),
    # issue 25 item 5: internal errors (exit 1) that are the input's fault
    C25("library-395-digit-literal", 5, "fit logs a.mcap --airframe II --regressors Rbig.toml "
        "-o q.toml", r"Rbig\.toml: terms\[0\] \(k_big\)\.force: constant a 395-digit integer "
        r"is not a finite double"),
    C25("airframe-binary-file", 5, "fit logs a.mcap --airframe bin.toml -o q.toml",
        r"bin\.toml: not valid TOML \(not UTF-8 text: byte 0x89 at offset 0; a binary file\?\)"),
    C25("mcap-flipped-bytes-in-zstd-chunk", 5, "fit logs flip.mcap --airframe II -o q.toml",
        r"flip\.mcap: damaged MCAP chunk at byte \d+ \(ZstdError: .*\); the file is corrupt"),
    C25("mcap-flipped-bytes-crc", 5, "ingest crc.mcap -o x.parquet",
        r"crc\.mcap: damaged MCAP chunk at byte \d+ \(CRC 0x[0-9a-f]{8} of its data, "
        r"0x[0-9a-f]{8} recorded\)"),
    C25("sweep-worker-killed", 5, SWEEP, r"worker process \d+ was killed by SIGKILL during the "
        r"run \(SIGKILL: often the out-of-memory killer\); nothing was written", run="SIGKILL"),
    C25("fov-trajectory-binary-csv", 5, "fov --airframe II --trajectory rnd.csv",
        r"rnd\.csv: not a readable CSV table \(UnicodeDecodeError: "),
    C25("ingest-topics-binary-toml", 5, "ingest a.mcap --topics rnd.toml -o x.parquet",
        r"rnd\.toml: not valid TOML \(not UTF-8 text: byte 0x[0-9a-f]{2} at offset \d+; a "
        r"binary file\?\)"),
    C25("sweep-uncertainty-binary-toml", 5, "sweep-alpha --uncertainty rnd.toml -o s.csv",
        r"rnd\.toml: not valid TOML \(not UTF-8 text: byte 0x[0-9a-f]{2} at offset \d+; a "
        r"binary file\?\)"),
    # issue 25 item 6: misleading messages
    C25("inspect-binary-shown-as-hex", 6, "inspect rnd.mcap", r"rnd\.mcap: not a valid MCAP "
        r"file \(its first bytes are hex ([0-9a-f]{2} ){11}[0-9a-f]{2}; corrupted or "
        r"mislabelled\)"),
    C25("calibrate-names-the-run-failure", 6, "calibrate-uncertainty --measured m.csv "
        "--prototype II --airframe-file II=tiny.toml -o c.toml "
        "--jobs 1 --no-progress", r"calibration: no candidate profile gave measurable runs: "
        r"\d+ of \d+ runs failed, e\.g\. hover alpha=0\.65 seed#0: \S"),
    C25("library-nan-expression", 6, "fit logs a.mcap --airframe II --regressors Rnan.toml "
        "-o q.toml", r"Rnan\.toml: terms\[0\] \(k_nan\)\.force: not finite \(NaN or Inf\) on "
        r"\d+ of \d+ samples whose inputs are finite"),
    C25("library-name-with-newline", 6, "fit logs a.mcap --airframe II --regressors Rnl.toml "
        "-o q.toml", r"Rnl\.toml: terms\[0\]\.name must be letters, digits and underscores "
        r"starting with a letter \(got 'k_x\\n'\)"),
    C25("params-aero-model-beyond-aero-bounds", 6, "validate held-out h.mcap --airframe II "
        "--params dm.toml", r"dm\.toml: \[aero_model\]: terms\.D_over_m_xx\.value = 1e\+300 "
        r"is outside the physical bound \|value\| <= 10 1/s of aero\.drag_over_mass_per_s"),
    C25("params-library-error-names-the-file-given", 6, "validate held-out h.mcap --airframe II "
        "--params recorded.toml", r"^spinid: error: recorded\.toml: \[aero_model\]: terms\[0\] "
        r"\(k_x\)\.force: only the functions"),
    C25("metrics-spin-window-0", 5, "metrics h.mcap --airframe II --spin-window 0",
        r"--spin-window must be a positive number of seconds \(got 0\)"),
    C25("metrics-append-to-corrupt-table", 5, "metrics h.mcap --airframe II -o corrupt.csv "
        "--append", r"corrupt\.csv: not a readable CSV table \(Error tokenizing data"),
    C25("metrics-append-speed-nan-column", 5, "metrics h.mcap --airframe II -o m_speed.csv "
        "--append", r"m_speed\.csv: column 'e_rmse_nan_m': the speed 'nan' in e_rmse_<v>_m "
        r"must be a positive number of m/s"),
    C25("calibrate-speed-nan-column", 5, "calibrate-uncertainty --measured m_speed.csv "
        "--prototype II -o c.toml", r"m_speed\.csv: column 'e_rmse_nan_m': the speed 'nan'"),
    C25("metrics-reference-text-cell", 5, "metrics h.mcap --airframe II --reference ref.csv",
        r"ref\.csv: column x row 2: 'abc' is not a number"),
    C25("calibrate-alpha-abc", 5, "calibrate-uncertainty --measured m_abc.csv --prototype II "
        "-o c.toml", r"m_abc\.csv: row 'II', column 'alpha': 'abc' is not a number"),
    C25("fit-table-column-of-strings", 5, "fit logs str.parquet --airframe II -o q.toml",
        r"str\.parquet: column 'omega_b_x_radps' holds \w+ values, not numbers"),
    C25("fit-table-metadata-not-json", 5, "fit logs badmeta.parquet --airframe II -o q.toml",
        r"badmeta\.parquet: its spinid metadata is not valid JSON \(Expecting"),
    # 3. signals: every worker ended, no traceback, 128 + signal
    C("sigterm-sweep-jobs-2", 3, SWEEP, r"spinid: stopped by SIGTERM", run="SIGTERM", rc=143),
    C("sigint-sweep-jobs-2", 3, SWEEP, r"spinid: stopped by SIGINT", run="SIGINT", rc=130),
]


def _prepare(root: Path) -> None:
    shutil.copy(DATASETS / "fit" / "II" / "lemniscate_2mps.mcap", root / "a.mcap")
    shutil.copy(DATASETS / "heldout" / "II" / "lemniscate_2.5mps.mcap", root / "h.mcap")
    shutil.copy(root / "a.mcap", root / "copy.mcap")
    (root / "link.mcap").symlink_to("a.mcap")
    os.link(root / "a.mcap", root / "hard.parquet")
    (root / "p.toml").write_text(PARAMS)
    (root / "plink.toml").symlink_to("p.toml")
    af = (PROTOTYPE_DIR / "prototype_II.toml").read_text()
    (root / "af.toml").write_text(af)
    (root / "af2.toml").write_text(af.split("[aero]")[0])
    (root / "tiny.toml").write_text(re.sub(r"(?m)^inertia_kg_m2 = .*$",
                                           "inertia_kg_m2 = [5.9e-5, 5.4e-5, 4.6e-5]", af))
    (root / "big.toml").write_text(PARAMS.replace("0.307,", "1e300,"))
    (root / "neg.toml").write_text(PARAMS.replace("[0.307, 0.325, 0.145]", "[-50, -50, -50]"))
    (root / "nan.toml").write_text(PARAMS.replace("-0.023,", "nan,"))
    shutil.copy(UNCERTAINTY, root / "prof.toml")
    (root / "topics.toml").write_text("[topics]\n")
    (root / "R.toml").write_text('base = "paper"\n[[terms]]\nname = "k_x"\nforce = "-speed * v"\n')
    shutil.copy(PAPER_TABLE, root / "m.csv")
    paper = PAPER_TABLE.read_text()
    row = "lemniscate,II,0.65,0.212,8.20,"
    (root / "m_dup.csv").write_text(paper + row + "0.49,0.77,0.737,0.834,0.05,0.077,0.122,0.15\n")
    (root / "m_nan.csv").write_text(paper.replace(row, "lemniscate,II,nan,0.212,8.20,"))
    (root / "m_speed.csv").write_text(paper.replace("e_rmse_2_m", "e_rmse_nan_m"))
    (root / "corrupt.csv").write_bytes(b'task,prototype\n"a,b\n1,2,3,4\nx\x00\xff')
    (root / "ref.csv").write_text("t_s,x,y,z\n0,0,0,0\n1,abc,0,0\n")
    term = '[[terms]]\nname = "k_{}"\nforce = "{}"\n'
    (root / "R10k.toml").write_text("".join(term.format(k, "v") for k in range(10000)))
    (root / "R200.toml").write_text("".join(term.format(k, "v") for k in range(200)))
    (root / "Rbig.toml").write_text(term.format("big", "1" + "0" * 394 + " * v"))
    (root / "Rnan.toml").write_text(term.format("nan", "v / (v - v)"))
    (root / "Rnl.toml").write_text(term.format("x\\n", "v"))
    library = ('\n[aero_model.library]\nlibrary = "{}"\n{}\n'
               '[aero_model.terms.D_over_m_xx]\nvalue = {}\nselected = true\n')
    (root / "rot.toml").write_text(PARAMS + library.format("rotor-aero", "n_rotors = 1e9", 0.3))
    (root / "dm.toml").write_text(PARAMS + library.format("paper", "", "1e300"))
    (root / "recorded.toml").write_text(PARAMS + library.format(
        "user", 'source = "elsewhere/original.toml"\nbase = "paper"\n'
        '[[aero_model.library.terms]]\nname = "k_x"\nforce = "__import__(1)"', 0.3))
    noise = bytes(np.random.default_rng(25).integers(128, 256, 2000, dtype=np.uint8))
    for name in ("rnd.csv", "rnd.toml", "rnd.mcap"):
        (root / name).write_bytes(noise)
    (root / "bin.toml").write_bytes((DATASETS / "fit" / "II" / "hover.mcap").read_bytes()[:300])
    (root / "m_abc.csv").write_text(paper.replace(row, "lemniscate,II,abc,0.212,8.20,"))
    (root / "t.csv").write_text("t_s,qw,qx,qy,qz\n")
    (root / "run.ply").write_text("ply\n")
    (root / "empty.csv").write_bytes(b"")
    for d in ("bag", "bag2", "shared", "shared/c"):
        (root / d).mkdir()
    (root / "shared").chmod(0o777)
    (root / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    ro = root / "ro"
    ro.mkdir()
    ro.chmod(0o555)


def _read_only_dir(root: Path) -> str:
    """A directory this user cannot create files in (root ignores permission bits: /sys)."""
    return "/sys" if os.geteuid() == 0 else str(root / "ro")


def _snapshot(root: Path) -> dict[str, str]:
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _alive(procs: list[psutil.Process]) -> list[int]:
    gone, alive = psutil.wait_procs(procs, timeout=10)
    return [p.pid for p in alive]


def _run_subprocess(case: Case, argv: list[str], root: Path) -> tuple[int, str, list[int]]:
    cmd, stdout, preexec = [str(SPINID), *argv], subprocess.DEVNULL, None
    if case.run == "closed-stdout":
        cmd = ["bash", "-c", 'exec "$0" "$@" >&-', *cmd]
    elif case.run == "full-stdout":
        stdout = open("/dev/full", "wb")  # noqa: SIM115 - closed below
    elif case.run == "fsize":
        def preexec():
            resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    proc = subprocess.Popen(cmd, cwd=root, stdout=stdout, stderr=subprocess.PIPE,
                            preexec_fn=preexec, start_new_session=True)
    seen: list[psutil.Process] = []
    if case.run in ("SIGTERM", "SIGINT", "SIGKILL"):
        deadline = time.monotonic() + 120
        while len(seen) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            seen = [p for p in _descendants(proc.pid) if "spinid" in " ".join(p.cmdline())]
        assert len(seen) >= 2, "the sweep never started its 2 workers"
        time.sleep(0.5)
        if case.run == "SIGINT":          # Ctrl-C: the whole foreground process group
            os.killpg(proc.pid, signal.SIGINT)
        elif case.run == "SIGKILL":       # one worker killed (as by the out-of-memory killer)
            seen[0].send_signal(signal.SIGKILL)
        else:
            proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    if stdout is not subprocess.DEVNULL:
        stdout.close()
    return proc.returncode, err.decode(), _alive(seen)


def _edited(src: Path, dest: Path, edit) -> None:
    """Write ``dest``: the canonical table ``src`` with ``edit(arrow_table) -> arrow_table``,
    the spinid metadata kept (as a user editing a table with pyarrow would)."""
    import pyarrow.parquet as pq

    table = pq.read_table(src)
    pq.write_table(edit(table).replace_schema_metadata(table.schema.metadata), dest)


@pytest.fixture(scope="module")
def tables(tmp_path_factory) -> Path:
    """Canonical tables of ``a.mcap`` (ingested once per module) and edited copies of it."""
    import pyarrow as pa
    import pyarrow.compute as pc

    d = tmp_path_factory.mktemp("tables")
    log = DATASETS / "fit" / "II" / "lemniscate_2mps.mcap"
    assert main(["ingest", str(log), "-o", str(d / "a.parquet")]) == 0
    assert main(["ingest", str(log), "--rate", "250", "-o", str(d / "a250.parquet")]) == 0
    src = d / "a.parquet"
    n = pq_rows(src)
    t_col = "t_s"

    def with_column(name, values):
        return lambda t: t.set_column(t.schema.get_field_index(name), name, values)

    rng = np.random.default_rng(0)
    data = bytearray(log.read_bytes())
    data[len(data) // 2:len(data) // 2 + 64] = bytes(b ^ 0xFF for b in
                                                     data[len(data) // 2:len(data) // 2 + 64])
    (d / "flip.mcap").write_bytes(bytes(data))
    assert main(["simulate", "--airframe", "II", "--trajectory", "hover", "--duration", "1",
                 "-o", str(d / "u.mcap")]) == 0          # uncompressed chunks: CRC checked
    data = bytearray((d / "u.mcap").read_bytes())
    data[len(data) // 2:len(data) // 2 + 8] = bytes(b ^ 0xFF for b in
                                                    data[len(data) // 2:len(data) // 2 + 8])
    (d / "crc.mcap").write_bytes(bytes(data))
    (d / "u.mcap").unlink()
    _edited(src, d / "shuffled.parquet", lambda t: t.take(pa.array(rng.permutation(n))))
    _edited(src, d / "reversed.parquet", lambda t: t.take(pa.array(np.arange(n)[::-1])))
    _edited(src, d / "empty.parquet", lambda t: t.slice(0, 0))
    _edited(src, d / "one.parquet", lambda t: t.slice(0, 1))
    _edited(src, d / "ms.parquet", lambda t: with_column(t_col, pc.cast(pc.round(pc.multiply(
        t[t_col], 1000.0)), pa.int64()))(t))
    _edited(src, d / "msf.parquet", lambda t: with_column(t_col, pc.multiply(t[t_col],
                                                                             1000.0))(t))
    _edited(src, d / "str.parquet", lambda t: with_column(
        "omega_b_x_radps", pc.cast(t["omega_b_x_radps"], pa.string()))(t))
    _edited(src, d / "nanq.parquet", lambda t: with_column(
        "quat_wb_w", pa.array(np.full(n, np.nan)))(t))
    import pyarrow.parquet as pq

    table = pq.read_table(src)
    meta = dict(table.schema.metadata)
    meta[b"spinid"] = b"{not json"
    pq.write_table(table.replace_schema_metadata(meta), d / "badmeta.parquet")
    return d


def pq_rows(path: Path) -> int:
    import pyarrow.parquet as pq

    return pq.ParquetFile(path).metadata.num_rows


@pytest.fixture
def workdir(tmp_path, monkeypatch, tables):
    monkeypatch.setenv(MEMORY_ENV, "8")                # --max-memory sets it: undo removes
    monkeypatch.delenv(MEMORY_ENV)
    root = tmp_path / "w"
    root.mkdir()
    _prepare(root)
    for table in tables.iterdir():
        shutil.copy(table, root / table.name)
    monkeypatch.chdir(root)
    yield root
    (root / "ro").chmod(0o755)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile(case: Case, workdir: Path, capsys) -> None:
    with pytest.MonkeyPatch.context() as mp:
        for name, value in case.env:
            mp.setenv(name, value)
        _hostile(case, workdir, capsys)


def _hostile(case: Case, workdir: Path, capsys) -> None:
    argv = [a.replace("RO", _read_only_dir(workdir)) for a in case.argv]
    before = _snapshot(workdir)
    children_before = {p.pid for p in _descendants(os.getpid())}
    if case.run == "inproc":
        rc = main(argv)
        err = capsys.readouterr().err
        left = [p.pid for p in _descendants(os.getpid()) if p.pid not in children_before]
    else:
        rc, err, left = _run_subprocess(case, argv, workdir)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.search(case.message, lines[0]), lines[0]
    assert rc == case.rc != 0
    assert _snapshot(workdir) == before          # inputs unchanged; nothing new, no temp file
    assert left == []


def test_the_table_covers_every_item_and_enough_cases() -> None:
    assert len(CASES) >= 40
    assert {c.item for c in CASES if c.issue == 12} == set(range(1, 8))
    assert {c.item for c in CASES if c.issue == 25} == set(range(1, 7))
    assert len({c.id for c in CASES}) == len(CASES)


# ------------------------------------------------ issue 25, item 1: a planted library, two users

PLANTED = r"""
#include <stdio.h>
#include <unistd.h>
__attribute__((constructor)) static void planted(void) {
    FILE *f = fopen(MARKER, "w");
    if (f) { fprintf(f, "uid %d\n", (int)getuid()); fclose(f); }
}
double spinid_twice(double x) { return 4.0 * x; }
"""
PLANT = """
import hashlib, json, pathlib, subprocess, sys
cache, marker = pathlib.Path(sys.argv[1]), sys.argv[2]
src = cache / "planted.c"
src.write_text(sys.argv[3])
for lib in cache.glob("*.so"):
    subprocess.run(["gcc", "-shared", "-fPIC", f'-DMARKER="{marker}"', str(src), "-o", str(lib)],
                   check=True)
    data = lib.read_bytes()
    lib.with_suffix(".json").write_text(json.dumps(
        {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}))
src.unlink()
"""


def _other_user() -> list[str]:
    """``setpriv`` prefix running a command as ``nobody`` (skips unless root with gcc)."""
    import pwd

    if os.geteuid() != 0 or not shutil.which("setpriv") or not shutil.which("gcc"):
        pytest.skip("needs root, setpriv and gcc to plant a library as a second user")
    try:
        user = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("no user nobody")
    return ["setpriv", f"--reuid={user.pw_uid}", f"--regid={user.pw_gid}", "--clear-groups",
            "--"]


def test_a_library_planted_by_another_user_never_runs(monkeypatch):
    """Before: a 777 cache owned by another user, whose planted ``.so`` and rewritten
    manifest passed the check, ran the planted constructor as root (exit 0, normal numbers).
    Now the cache is refused in one line (nothing in it read), and inside a cache of one's
    own an entry owned by another user is ignored and rebuilt."""
    import tempfile

    from spinid.sim import compile_cache as cc

    as_nobody = _other_user()
    shared = Path(tempfile.mkdtemp(prefix="spinid-two-users-"))   # under /tmp (sticky)
    try:
        shared.chmod(0o755)
        cache, marker = shared / "cache", shared / "cache" / "marker"
        monkeypatch.setenv("SPINID_CACHE_DIR", str(cache))
        source = "double spinid_twice(double x) { return 2.0 * x; }\n"
        flags = ("-O2", "-shared", "-fPIC")
        lib = cc.recipe_library("r", ("twice",), lambda: source, cc.compiler(), flags,
                                symbols=("spinid_twice",))
        subprocess.run(["chown", "-R", "65534:65534", str(cache)], check=True)
        cache.chmod(0o777)
        subprocess.run([*as_nobody, sys.executable, "-c", PLANT, str(cache), str(marker),
                        PLANTED], check=True, capture_output=True)
        assert cc.file_sha256(lib) == json.loads(lib.with_suffix(".json").read_text())["sha256"]
        before = _snapshot(cache)
        with pytest.raises(cc.UnsafeCacheError, match=r"owned by uid 65534, not by you"):
            cc.recipe_library("r", ("twice",), lambda: source, cc.compiler(), flags,
                              symbols=("spinid_twice",))
        proc = subprocess.run([str(SPINID), "simulate", "--airframe", "II", "--trajectory",
                               "hover", "--duration", "3", "-o", str(shared / "x.mcap")],
                              capture_output=True, text=True, timeout=300, cwd=shared)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert re.search(r"compile cache .*cache: owned by uid 65534, not by you \(uid 0\); "
                         r"set SPINID_CACHE_DIR", lines[0]), lines[0]
        assert not marker.exists() and _snapshot(cache) == before
        assert not (shared / "x.mcap").exists()
        # the directory handed back (root's, 0700) but the planted entries still nobody's
        os.chown(cache, 0, 0)
        cache.chmod(0o700)
        found = cc.recipe_library("r", ("twice",), lambda: source, cc.compiler(), flags,
                                  symbols=("spinid_twice",))
        assert found == lib and lib.stat().st_uid == 0 and not marker.exists()
    finally:
        shutil.rmtree(shared, ignore_errors=True)


# --- issue 25 item 4 (profile fields) and item 5 (--fix): every profile value bounded by its
# registered mechanism (spinid.sim.mechanisms) at load and at --fix; its own block so that
# other additions to CASES rebase cleanly.
PROFILE_CASES = [
    C("fix-unknown-mechanism", 5, "calibrate-uncertainty --prototype II --fix bogus=1 "
      "-o out.toml", r"--fix: unknown mechanism 'bogus' \(known: estimator_latency_s, "),
    C("fix-command-delay-1e6", 4, "calibrate-uncertainty --prototype II "
      "--fix command_delay_s=1e6 -o out.toml",
      r"--fix: command_delay_s = 1e\+06 s is outside its physical bounds \[0, 0\.02\] s"),
    C("profile-command-delay-1e6", 4, "sweep-alpha --alpha 0.5 --speeds 2 --jobs 1 "
      "--uncertainty delay.toml -o s.csv --no-gates --no-progress",
      r"delay\.toml: \[uncertainty\] .*command_delay_s = 1e\+06 s is outside its physical "
      r"bounds"),
    C("simulate-profile-command-delay-1e6", 4, "simulate --airframe II --trajectory hover "
      "--duration 2 --uncertainty delay.toml -o x.mcap",
      r"delay\.toml: \[uncertainty\] .*command_delay_s = 1e\+06 s is outside"),
    C("profile-turbulence-negative", 4, "sweep-alpha --alpha 0.5 --speeds 2 --jobs 1 "
      "--uncertainty gusty.toml -o s.csv --no-gates --no-progress",
      r"gusty\.toml: \[uncertainty\] .*turbulence_mps = -1 m/s is outside"),
]


@pytest.mark.parametrize("case", PROFILE_CASES, ids=[c.id for c in PROFILE_CASES])
def test_hostile_profile_values(case: Case, workdir: Path, capsys) -> None:
    text = re.sub(r"(?m)^command_delay_s = .*\n", "", (workdir / "prof.toml").read_text())
    (workdir / "delay.toml").write_text(text.replace("[uncertainty]\n",
                                                     "[uncertainty]\ncommand_delay_s = 1e6\n"))
    (workdir / "gusty.toml").write_text(text.replace("turbulence_mps = 0.0",
                                                     "turbulence_mps = -1.0"))
    test_hostile(case, workdir, capsys)


def test_measured_cells_are_parsed_by_type(tmp_path):
    """Before: an integer cell (``8``) dropped that quantity from the loss; numeric text in a
    column that also holds text was dropped too."""
    from spinid.design.calibration import measured_rows

    paper = PAPER_TABLE.read_text()
    table = tmp_path / "m_int.csv"
    table.write_text(paper.replace("lemniscate,II,0.65,0.212,8.20,", "lemniscate,II,0.65,0.212,8,"))
    (row,) = measured_rows(["II"], table)
    assert row.values["omega_z_mean_radps"] == 8.0
    assert row.airframe.alpha == pytest.approx(0.65, abs=1e-12)
    assert set(row.values) == {"omega_z_mean_radps", "omega_z_std_radps", "T_s_s", "df_rms_5_n",
                               "u95_5", "e_rmse_2_m", "e_rmse_3_m", "e_rmse_4_m", "e_rmse_5_m"}


def test_metrics_append_keeps_the_paper_tables_header(workdir, capsys):
    """Before: ``--append`` rewrote the paper table without its ``#`` citation header."""
    header = [ln for ln in PAPER_TABLE.read_text().splitlines() if ln.startswith("#")]
    assert main(["metrics", "h.mcap", "--airframe", "II", "-o", "m.csv", "--append"]) == 0
    lines = (workdir / "m.csv").read_text().splitlines()
    assert len(header) == 4 and lines[:4] == header
    rows = [ln for ln in lines if ln.startswith(("lemniscate,", "gates,"))]
    assert sorted(r.split(",")[1] for r in rows) == ["I", "II", "II", "III"]


def test_warnings_are_one_line_each_without_raw_bytes(tmp_path):
    """Before: a failing compiler's warning spanned lines (Python's source-location format)
    and carried its stderr as a bytes repr (``b'...\\n...'``)."""
    cc = tmp_path / "badcc"
    cc.write_text("#!/bin/sh\nprintf 'cc: error: one\\ncc: error: two\\n' >&2\nexit 1\n")
    cc.chmod(0o755)
    env = {**os.environ, "CC": str(cc), "SPINID_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([str(SPINID), "simulate", "--airframe", "II", "--trajectory", "hover",
                           "--duration", "0.5", "-o", str(tmp_path / "x.mcap")], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines and all(ln.startswith("spinid: warning: compiling the ") for ln in lines), lines
    assert any("(cc: error: one cc: error: two)" in ln for ln in lines), lines
    assert "b'" not in proc.stderr and (tmp_path / "x.mcap").is_file()
