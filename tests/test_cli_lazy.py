"""The command line loads lazily: ``--help`` imports no command module, each command only
what it needs; the static command table matches what the modules register."""

from __future__ import annotations

import json
import subprocess
import sys

from spinid.cli import COMMANDS, module_commands

HEAVY = ("numpy", "pandas", "scipy", "casadi", "matplotlib", "rosbags", "mcap", "pyarrow",
         "bokeh")


def _modules_after(argv: list[str]) -> set[str]:
    """Top-level modules imported by ``spinid <argv>`` in a fresh interpreter."""
    code = (f"import sys, json\nfrom spinid.cli import main\nrc = main({argv!r})\n"
            "print(json.dumps(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


def test_the_table_lists_every_registered_command_with_its_own_help():
    registered = {}
    for module in sorted({m for m, _ in COMMANDS.values()}):
        registered.update({name: (module, cmd) for name, cmd in module_commands(module).items()})
    assert sorted(registered) == sorted(COMMANDS)
    for name, (module, text) in COMMANDS.items():
        got_module, cmd = registered[name]
        assert got_module == module, name
        assert " ".join(cmd.help.split()).startswith(text), name


def test_help_imports_no_command_module_and_no_numerics():
    loaded = _modules_after(["--help"])
    assert not any(m.startswith("spinid.cli.") for m in loaded)
    assert not loaded & set(HEAVY)


def test_airframe_show_imports_only_numpy_of_the_heavy_libraries():
    loaded = {m.split(".")[0] for m in _modules_after(["airframe", "show", "II"])}
    assert "numpy" in loaded and not loaded & (set(HEAVY) - {"numpy"})
    assert "spinid.cli.sim" not in _modules_after(["fit", "--help"])


def test_simulate_bench_does_not_load_the_closed_loop_simulator(tmp_path):
    loaded = _modules_after(["simulate-bench", "--airframe", "II", "--rotor", "1",
                             "-o", str(tmp_path / "b.csv")])
    assert "spinid.sim.bench" in loaded and "casadi" not in loaded
    assert "spinid.sim.runner" not in loaded


def test_simulate_writing_a_log_imports_neither_pandas_nor_scipy(tmp_path):
    """The simulator's start-up (issue 16): its results are columns, the yaw law's
    calibration and the short AR(1) noise recursions need no scipy; cached compiled
    libraries are found without building casadi graphs."""
    loaded = {m.split(".")[0] for m in _modules_after(
        ["simulate", "--airframe", "II", "--duration", "3", "-o", str(tmp_path / "r.mcap")])}
    assert {"casadi", "rosbags", "mcap"} <= loaded
    assert not loaded & {"pandas", "scipy", "pyarrow", "matplotlib"}
