"""One test (or a few) per deliverable of issue 12; the situations themselves are in
``test_hostile.py``."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import typer

from spinid.cli import app, main
from spinid.cli.guard import OverwriteError, check_files, guarded
from spinid.design.executor import ExecutorConfig, execute
from spinid.errors import AirframeError, LogError, OutputError, ResourceError
from spinid.limits import ENV, check_memory, memory_limit_bytes
from spinid.model.airframe import PROTOTYPE_DIR, load_airframe
from spinid.shutdown import Stopped
from spinid.sim.budget import BYTES_PER_SIMULATED_S, check_flight
from spinid.sim.metrics import spin_model_disagreement

ROOT = Path(__file__).resolve().parents[1]
SPINID = Path(sys.executable).with_name("spinid")
LOG = ROOT / "datasets" / "fit" / "II" / "lemniscate_2mps.mcap"
AIRFRAME = (PROTOTYPE_DIR / "prototype_II.toml").read_text()


def _square(x: int) -> int:
    return x * x


# ------------------------------------------------------------------ 1. one guard, every command


def _commands(group, prefix=()):
    ctx = typer.Context(group)
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        if hasattr(cmd, "list_commands"):
            yield from _commands(cmd, (*prefix, name))
        else:
            yield " ".join((*prefix, name)), cmd


#: options whose help mentions files or logs but that take no path
NOT_FILES = {"fmt", "compress", "keep_diverged", "readings", "metric_start", "spin_window",
             "spin_calibration", "max_evaluations", "note", "rate", "window", "allocation",
             "fix", "append", "speed", "if_ready", "trajectories"}
#: how a file-taking option is recognised: a Path annotation, or its help naming a file
FILE_HELP = re.compile(r"TOML|CSV|\.csv|\bfile|FILE|\.parquet|\blogs?\b|profile", re.I)


def _file_options(cmd) -> set[str]:
    import inspect

    annotations = {k: str(v.annotation)
                   for k, v in inspect.signature(cmd.callback).parameters.items()}
    return {p.name for p in cmd.params if p.name not in NOT_FILES
            and ("Path" in annotations.get(p.name, "") or FILE_HELP.search(p.help or ""))}


def test_every_command_that_writes_is_guarded_on_all_its_file_options():
    """Every option that takes a file (``--regressors R.toml``, ``--airframe-file P=A.toml``
    included) of a command that writes is a declared input or output of the guard."""
    outputs = {"output", "report", "grid_csv", "history_csv", "points_csv"}
    writers, seen = 0, set()
    for name, cmd in _commands(typer.main.get_command(app)):
        params = {p.name for p in cmd.params}
        if not params & outputs:
            continue
        writers += 1
        spec = getattr(cmd.callback, "spinid_guard", None)
        assert spec is not None, f"spinid {name} writes files but is not @guarded"
        assert params & outputs <= set(spec["outputs"]), name
        files = _file_options(cmd)
        seen |= files
        undeclared = files - set(spec["inputs"]) - set(spec["outputs"])
        assert not undeclared, f"spinid {name}: file options {undeclared} not guarded"
    assert writers >= 9
    assert {"regressors", "airframe_file", "uncertainty", "measured", "reference"} <= seen


def test_guard_follows_symlinks_hard_links_and_bag_directories(tmp_path):
    log = tmp_path / "a.mcap"
    log.write_bytes(b"log")
    (tmp_path / "sym").symlink_to(log)
    os.link(log, tmp_path / "hard")
    bag = tmp_path / "bag"
    bag.mkdir()
    for out, cause in ((log, "would overwrite"), (tmp_path / "sym", "would overwrite"),
                       (tmp_path / "hard", "would overwrite"),
                       (bag / "metadata.yaml", "would overwrite the input log " + str(bag)),
                       (tmp_path, "is a directory"), (Path("/dev/null"), "not a regular"),
                       (tmp_path / ("y" * 256), "File name too long")):
        with pytest.raises(OverwriteError, match=re.escape(cause)):
            check_files({"logs": [log, bag]}, {"output": out})
    with pytest.raises(OverwriteError, match="is also the -o output"):
        check_files({}, {"output": tmp_path / "o", "report": tmp_path / "sub" / ".." / "o"})
    # distinct files, prototype names and missing paths pass
    check_files({"logs": [log], "airframe": "II", "params": tmp_path / "nope.toml"},
                {"output": tmp_path / "p.toml", "report": None})
    # NAME=PATH inputs are read as the command parses them, spaces around either side stripped
    airframe = tmp_path / "af.toml"
    airframe.write_text("")
    for item in (f"II={airframe}", f"II= {airframe}", f" II =  {airframe} "):
        with pytest.raises(OverwriteError, match="would overwrite the input --airframe-file"):
            check_files({"airframe_file": [item]}, {"output": airframe})


def test_guarded_keeps_the_signature_and_refuses_unknown_names():
    @guarded(inputs=("src",), outputs=("dst",))
    def cmd(src: Path, dst: Path | None = None) -> str:
        return "ran"

    import inspect

    assert list(inspect.signature(cmd).parameters) == ["src", "dst"]
    assert cmd(Path("a"), Path("b")) == "ran"
    with pytest.raises(TypeError, match="not parameters"):
        guarded(outputs=("output",))(lambda dst: None)


# ------------------------------------------------------------------ 2. bounds before allocation


def test_memory_limit_default_env_and_flag(monkeypatch, capsys):
    monkeypatch.delenv(ENV, raising=False)
    assert 0 < memory_limit_bytes() <= 8 * 2**30
    monkeypatch.setenv(ENV, "0.5")
    assert memory_limit_bytes() == 0.5 * 2**30
    with pytest.raises(ResourceError, match=r"needs about 1 GiB of memory, over the 0\.5 GiB "
                                            r"limit; use fewer things, or raise the limit"):
        check_memory(2**30, "x", "fewer things")
    with pytest.raises(ResourceError, match="unbounded"):
        check_memory(float("inf"), "x", "y")
    # a flight of an hour fits the default limit; the flag lifts the limit for a longer one
    monkeypatch.delenv(ENV)
    check_flight(3600.0, "hour", "shorter")
    with pytest.raises(ResourceError):
        check_flight(1e5, "day", "shorter")
    assert main(["--max-memory", "1e6", "airframe", "check", "II"]) == 0
    assert memory_limit_bytes() == 1e6 * 2**30
    check_flight(1e5, "day", "shorter")
    assert BYTES_PER_SIMULATED_S >= 1e6            # measured ~1 MB/s (spinid.sim.budget)


def test_jobs_clamped_to_the_cpus_and_the_runs():
    cpus = os.cpu_count() or 1
    assert ExecutorConfig(jobs=1000).workers == cpus
    run = execute(_square, [2, 3], key=lambda x: x, config=ExecutorConfig(jobs=1000))
    assert run.results == {2: 4, 3: 9}
    assert run.workers == min(2, cpus)


def test_read_log_refuses_bad_rates_before_opening(tmp_path):
    from spinid.logs import read_log

    for rate in (0.0, -5.0, float("nan"), 1e7):
        with pytest.raises(LogError, match=r"--rate must be a number of Hz in \(0, 100000\]"):
            read_log(tmp_path / "does-not-exist.mcap", rate_hz=rate)


# ------------------------------------------------------------------ 3. signals (real ones)


def _no_traceback_one_line(err: str, pattern: str) -> None:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.search(pattern, lines[0]), err


def test_sigterm_mid_atomic_write_removes_the_temporary_file(tmp_path):
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        from spinid.atomic import atomic_output
        from spinid.shutdown import Stopped, handled_signals
        try:
            with handled_signals(), atomic_output({str(tmp_path / "out.csv")!r}) as tmp:
                tmp.write_text("half")
                print("writing", flush=True)
                time.sleep(60)
        except Stopped as exc:
            sys.exit(exc.exit_code)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "writing\n"
    assert len(list(tmp_path.glob(".out.csv.*.tmp"))) == 1
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_sigterm_while_simulate_writes_its_log_removes_the_temporary_bag(tmp_path):
    proc = subprocess.Popen([str(SPINID), "simulate", "--airframe", "II", "--trajectory",
                             "hover", "--duration", "20", "-o", "y.mcap"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".spinid-log-*")) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    _no_traceback_one_line(err, r"^spinid: stopped by SIGTERM$")
    assert list(tmp_path.iterdir()) == []


def _ignores_sigint(pid: int) -> bool:
    """Whether the process ignores SIGINT now (Linux /proc: the SigIgn mask's bit 2)."""
    status = Path(f"/proc/{pid}/status").read_text()
    return bool(int(re.search(r"SigIgn:\s*([0-9a-f]+)", status).group(1), 16) & 2)


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="needs Linux /proc")
def test_ctrl_c_on_a_dask_sweep_ends_every_worker_without_tracebacks(tmp_path):
    proc = subprocess.Popen([str(SPINID), "sweep-alpha", "--alpha", "0.5,0.65", "--speeds", "2",
                             "--jobs", "2", "--executor", "dask", "--no-gates", "--no-progress",
                             "-o", "s.csv"], cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    me = psutil.Process(proc.pid)
    deadline = time.monotonic() + 120
    workers: list[psutil.Process] = []
    while proc.poll() is None and (len(workers) < 2 or _ignores_sigint(proc.pid)):
        assert time.monotonic() < deadline            # two Dask workers up, cluster started
        time.sleep(0.1)
        workers = [p for p in me.children(recursive=True)
                   if "spawn_main" in " ".join(p.cmdline())]
    assert len(workers) == 2
    tree = me.children(recursive=True)
    os.killpg(proc.pid, signal.SIGINT)                     # the terminal's Ctrl-C
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    _no_traceback_one_line(err, r"^spinid: stopped by SIGINT$")
    _, alive = psutil.wait_procs(tree, timeout=10)
    assert alive == []
    assert list(tmp_path.iterdir()) == []


def test_stopped_exit_codes():
    assert Stopped(signal.SIGINT).exit_code == 130
    assert Stopped(signal.SIGTERM).exit_code == 143


# ------------------------------------------------------------------ 4. OS errors


def test_os_errors_name_the_path_and_the_cause(tmp_path, monkeypatch):
    from spinid.atomic import atomic_write_text, write_error

    assert str(write_error("o.csv", OSError("Detail: [errno 28] No space left"))) == \
        "o.csv: cannot write (No space left on device)"
    monkeypatch.setattr("spinid.atomic.tempfile.mkstemp",
                        lambda **kw: (_ for _ in ()).throw(PermissionError(13, "denied", "x")))
    with pytest.raises(OutputError, match=r"o\.csv: cannot write \(Permission denied\)"):
        atomic_write_text(tmp_path / "o.csv", "x")
    monkeypatch.undo()
    with pytest.raises(OutputError, match=r"File name too long: 264 bytes"):
        atomic_write_text(tmp_path / ("é" * 130 + ".csv"), "x")     # 134 chars, 264 bytes
    name = "z" * 250 + ".csv"               # legal 254-byte name: the temporary name fits too
    atomic_write_text(tmp_path / name, "ok")
    assert [p.name for p in tmp_path.iterdir()] == [name]


# ------------------------------------------------------------------ 5. duplicate inputs


def test_duplicates_refused_by_path_and_content_not_by_size(tmp_path):
    a, b, c = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    a.write_bytes(b"same")
    b.write_bytes(b"same")
    c.write_bytes(b"diff")                   # same size, other bytes: a different log
    check_files({"logs": [a, c]}, {}, distinct=("logs",))
    with pytest.raises(OverwriteError, match=r"log .*b\.mcap has the same content as .*a\.mcap"):
        check_files({"logs": [a, c, b]}, {}, distinct=("logs",))
    with pytest.raises(OverwriteError, match="is given twice"):
        check_files({"logs": [a, tmp_path / "." / "a.mcap"]}, {}, distinct=("logs",))


# ------------------------------------------------------------------ 6. params files, divergence


def test_params_bounds_name_the_params_file(tmp_path):
    p = tmp_path / "p.toml"
    for body, pattern in (("drag_over_mass_per_s = [1e300, 0, 0]", "outside the physical"),
                          ("drag_over_mass_per_s = [-1.5, 0.3, 0.1]", "below -1 1/s"),
                          ("residual_rate_n_m_s = [[11, 0, 0], [0, 0, 0], [0, 0, 0]]",
                           r"11, outside the physical bound \|value\| <= 10 N m s"),
                          ("residual_bias_n_m = [inf, 0, 0]", "NaN or Inf")):
        p.write_text(f"[aero]\n{body}\n")
        with pytest.raises(AirframeError, match=rf"^{re.escape(str(p))}: aero\..*{pattern}"):
            load_airframe("II", p)
    p.write_text("[aero]\ndrag_over_mass_per_s = [0.4, -0.2, 0.1]\n")    # plausible fit
    assert load_airframe("II", p).aero.drag_over_mass[1, 1] == -0.2


def test_held_out_result_reports_non_finite_rmse():
    from spinid.validate.heldout import QUANTITIES, TIERS, HeldOutResult

    table = {tier: {"x": 1.0, "y": 1.0, "z": 1.0, "vector": 1.0} for tier in TIERS}
    res = HeldOutResult(table, {**table, "drag": {**table["drag"], "y": np.inf}}, "cmd", "gyro",
                        10, ["h.mcap"])
    assert res.non_finite() == ["angular/drag"]
    assert set(QUANTITIES) == {"translational", "angular"}


def test_a_diverged_flight_exits_3_unless_kept(tmp_path, capsys):
    af = tmp_path / "tiny.toml"
    af.write_text(re.sub(r"(?m)^inertia_kg_m2 = .*$", "inertia_kg_m2 = [5.9e-5, 5.4e-5, 4.6e-5]",
                         AIRFRAME))
    log = tmp_path / "d.mcap"
    argv = ["simulate", "--airframe", str(af), "--trajectory", "hover", "--duration", "2",
            "-o", str(log), "--json"]
    assert main(argv) == 3
    assert "diverged" in capsys.readouterr().err and not log.exists()
    assert main([*argv, "--keep-diverged"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"]["diverged"] == 1.0 and log.is_file()


# ------------------------------------------------------------------ 7. the small ones


def test_user_text_in_figures_is_literal(tmp_path):
    from spinid.report import plots

    fig = plots.fov_envelope({"spinning": (-32.0, 77.0)},
                             marks={plots.literal(r"$\bad{$ edge"): -18.4},
                             title=plots.literal("50$ and $x$"))
    fig.savefig(tmp_path / "f.png")               # unescaped: ValueError from mathtext
    assert (tmp_path / "f.png").stat().st_size > 0
    assert plots.literal("a$b") == r"a\$b"


def test_spin_model_disagreement_and_the_alpha_0999_warning(tmp_path, capsys):
    assert spin_model_disagreement(0.345, 0.019, "alpha 0.999") == (
        "alpha 0.999: the measured spin 0.345 rad/s is 18.2x the yaw-damping model's "
        "0.019 rad/s (eq. 3); the model does not describe this regime")
    assert spin_model_disagreement(7.5, 7.9, "II") is None
    assert spin_model_disagreement(1.0, 4.0, "x") is not None          # too slow counts too
    af = tmp_path / "a999.toml"
    af.write_text(re.sub(r"(?m)^alpha = \S+", "alpha = 0.999", AIRFRAME))
    assert main(["simulate", "--airframe", str(af), "--trajectory", "hover", "--duration",
                 "6"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"^spinid: warning: prototype-II hover: the measured spin .* is \d+(\.\d)?x "
                     r"the yaw-damping model's", err), err
