"""Readability of the main job's figures: the T_s vs e_RMSE labels of a fine alpha grid."""

from itertools import combinations

import numpy as np

from spinid.report import plots


def _label_boxes(fig):
    renderer = fig.canvas.get_renderer()
    return [t.get_window_extent(renderer) for t in fig.axes[0].texts
            if t.get_text().startswith("α")]


def test_tradeoff_labels_of_a_crowded_alpha_grid_do_not_overlap():
    alphas = np.round(np.arange(0.40, 0.901, 0.05), 2)
    T_s = 2 * np.pi / (40.0 * (1 - alphas) ** 1.2)          # clustered at small alpha
    e = np.where(alphas < 0.68, 0.5 - 0.55 * alphas, 0.13)   # flat tail: labels collide
    labels = [f"α={a:g}" for a in alphas]
    fig = plots.tradeoff(T_s, e, labels, selected="α=0.7")
    boxes = _label_boxes(fig)
    assert len(boxes) == len(labels)
    overlaps = [(i, j) for (i, a), (j, b) in combinations(enumerate(boxes), 2) if a.overlaps(b)]
    assert not overlaps
    selected = [t for t in fig.axes[0].texts if "(selected)" in t.get_text()]
    assert len(selected) == 1 and tuple(selected[0].xyann) == (8, 6)   # keeps its place


def test_params_and_table_outputs_are_ordinary_readable_files(tmp_path):
    from spinid.atomic import atomic_write_text

    out = tmp_path / "params.toml"
    atomic_write_text(out, "[aero]\n")
    assert out.stat().st_mode & 0o777 == 0o644
