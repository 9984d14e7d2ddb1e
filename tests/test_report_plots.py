"""Standard report plots: right panels, right numbers in legends, clear input errors."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.figure import Figure

from spinid.report import plots

RNG_SEED = 11


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend() or ax.figure.legends[0]
    return [t.get_text() for t in legend.get_texts()]


def _renders(fig: Figure) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"


def test_residuals_over_time_panels_and_rms():
    rng = np.random.default_rng(RNG_SEED)
    t = np.linspace(0, 10, 500)
    r3 = rng.normal(0, [0.1, 0.2, 0.3], (500, 3))
    r1 = 0.5 * np.sin(t)
    fig = plots.residuals_over_time(t, {"translational": r3, "yaw": r1}, ylabel="res")
    ax0, ax1 = fig.axes
    texts = _legend_texts(ax0)
    assert texts[2] == f"z (RMS {np.sqrt(np.mean(r3[:, 2] ** 2)):.3g})"
    assert _legend_texts(ax1) == [f"yaw (RMS {np.sqrt(np.mean(r1 ** 2)):.3g})"]
    assert ax1.get_xlabel() == "time [s]"
    _renders(fig)
    with pytest.raises(ValueError, match="yaw: 3 samples but t has 500"):
        plots.residuals_over_time(t, {"yaw": [1, 2, 3]}, ylabel="res")


def test_predicted_vs_measured_rmse_per_tier():
    rng = np.random.default_rng(RNG_SEED)
    t = np.linspace(0, 5, 400)
    meas = rng.normal(size=(400, 3))
    good = meas + 0.1 * rng.normal(size=(400, 3))
    bad = np.zeros((400, 3))
    fig = plots.predicted_vs_measured(t, meas, {"full": good, "rigid": bad})
    assert len(fig.axes) == 3
    texts = _legend_texts(fig.axes[1])
    assert texts[0] == "measured"
    assert texts[1] == f"full (RMSE {np.sqrt(np.mean((good[:, 1] - meas[:, 1]) ** 2)):.3g})"
    assert texts[2] == f"rigid (RMSE {np.sqrt(np.mean(meas[:, 1] ** 2)):.3g})"
    assert fig.axes[2].get_ylabel() == "$a_B$ (z) [m/s²]"
    _renders(fig)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        plots.predicted_vs_measured(t, meas[:, :2], {})


def test_spin_window_statistics_from_window():
    rng = np.random.default_rng(RNG_SEED)
    t = np.arange(0, 30, 0.01)
    w = np.where(t < 10, 0.5 * t, 5.0) + 0.1 * rng.standard_normal(t.size)
    fig = plots.spin_window(t, w, (12.0, 24.0))
    inside = (t >= 12) & (t <= 24)
    mean = np.mean(w[inside])
    text = fig.axes[0].texts[0].get_text()
    assert f"{mean:.3g}" in text and f"{2 * np.pi / mean:.3g}" in text
    fig2 = plots.spin_window(t, w, (12.0, 24.0), mean=7.0, std=0.5)
    assert "7 \\pm 0.5" in fig2.axes[0].texts[0].get_text()
    _renders(fig)
    with pytest.raises(ValueError, match="t1 > t0"):
        plots.spin_window(t, w, (5.0, 5.0))
    with pytest.raises(ValueError, match="no samples"):
        plots.spin_window(t, w, (40.0, 50.0))


def test_tracking_error_distributions_groups():
    rng = np.random.default_rng(RNG_SEED)
    errors = {(p, v): np.abs(rng.normal(0.02 * v, 0.01, 200))
              for p in ("I", "II", "III") for v in (2, 3, 4, 5)}
    del errors[("III", 5)]
    fig = plots.tracking_error_distributions(errors)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["2 m/s", "3 m/s", "4 m/s", "5 m/s"]
    assert len(ax.patches) == 11  # one box per (prototype, speed) present
    assert _legend_texts(ax) == ["I", "II", "III", "RMSE"]
    _renders(fig)


def test_trajectories_and_tradeoff_and_fov():
    t = np.linspace(0, 10, 200)
    ref = np.column_stack([np.sin(t), np.sin(2 * t), 1 + 0.1 * t])
    fig = plots.trajectories(ref, {"II": ref + 0.01}, t=t)
    top, side = fig.axes
    assert top.get_xlabel() == "x [m]" and side.get_xlabel() == "time [s]"
    assert len(top.lines) == 2
    _renders(fig)
    with pytest.raises(ValueError, match=r"flown\['II'\]"):
        plots.trajectories(ref, {"II": ref[:, :2]})

    fig = plots.tradeoff([0.57, 0.86, 1.34], [0.24, 0.15, 0.13], ["I", "II", "III"],
                         selected="II")
    labels = [t.get_text() for t in fig.axes[0].texts]
    assert "II  (selected)" in labels
    _renders(fig)
    with pytest.raises(ValueError, match="not one of the labels"):
        plots.tradeoff([1.0], [0.1], ["I"], selected="II")
    with pytest.raises(ValueError, match="differ"):
        plots.tradeoff([1.0, 2.0], [0.1], ["I", "II"])

    fig = plots.fov_envelope({"native": (-7, 52), "swept": (-32, 77)},
                             marks={"obstacle edge": -18.4})
    texts = _legend_texts(fig.axes[0])
    assert texts == ["native: -7.0° to +52.0°  (59°)", "swept: -32.0° to +77.0°  (109°)",
                     "obstacle edge (-18.4°)"]
    _renders(fig)
    with pytest.raises(ValueError, match="must exceed"):
        plots.fov_envelope({"bad": (10, 5)})


def test_same_data_same_png():
    t = np.linspace(0, 1, 100)

    def png():
        buf = io.BytesIO()
        plots.spin_window(t, 5 + np.sin(t), (0.2, 0.8)).savefig(
            buf, format="png", metadata={"Software": None})
        return buf.getvalue()

    assert png() == png()
