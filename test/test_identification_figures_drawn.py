"""`identify --figures` draws, per region, the measured steps and each model's simulation over
them, with the input below (the paper's Figs. 3-5): read through matplotlib's objects, not
from the PNG's size."""

import numpy as np
import pytest
from matplotlib.figure import Figure
from test_boundaries_identification import AMBIENT, K, staircase_csv

from pt326_identification.identification.identify import main as identify_main


@pytest.fixture
def drawn(tmp_path, monkeypatch):
    figures = []
    save = Figure.savefig

    def keep(fig, path, *args, **kwargs):
        figures.append((fig, path))
        return save(fig, path, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    csv = staircase_csv(tmp_path / "steps.csv", [0.0, 0.5, 1.5, 2.5])
    assert identify_main([str(csv), "--method", "steps", "--plant", "pt326", "--figures",
                          str(tmp_path / "figs")]) == 0
    return {path.name: fig for fig, path in figures}, np.loadtxt(csv, delimiter=",",
                                                               skiprows=1)


def test_one_figure_per_region_with_its_condition_in_the_title(drawn):
    figs, _ = drawn
    assert sorted(figs) == ["region_I.png", "region_II.png", "region_III.png"]
    titles = {name: fig.axes[0].get_title() for name, fig in figs.items()}
    assert titles == {"region_I.png": "Step response, region I (u < 1)",
                      "region_II.png": "Step response, region II (1 <= u < 2)",
                      "region_III.png": "Step response, region III (u >= 2)"}


@pytest.mark.parametrize("name,before,after", [("region_I.png", 0.0, 0.5),
                                               ("region_II.png", 0.5, 1.5),
                                               ("region_III.png", 1.5, 2.5)])
def test_each_figure_shows_its_step_its_models_and_its_input(drawn, name, before, after):
    figs, data = drawn
    t, u, y = data.T
    ax_y, ax_u = figs[name].axes
    by_label = {line.get_label(): line for line in ax_y.get_lines()}
    assert "measured" in by_label
    models = [label for label in by_label if label != "measured"]
    # every structure identify fitted, each once
    assert sorted(label.split(":")[0] for label in models) == [
        "first order", "first order + dead time", "second order + dead time",
        "two lags in parallel + dead time"]
    measured = by_label["measured"]
    x, ym = (np.asarray(a, dtype=float) for a in measured.get_data())
    # the measured points are the record's own samples over that step
    idx = np.searchsorted(t, x)
    assert np.allclose(t[idx], x) and np.array_equal(y[idx], ym)
    assert ym.min() == pytest.approx(AMBIENT + K * before, abs=0.01)
    assert ym.max() == pytest.approx(AMBIENT + K * after, abs=0.01)
    for label in models:  # each model follows the data closely (a noiseless first order)
        model_y = np.asarray(by_label[label].get_ydata(), dtype=float)
        assert len(model_y) == len(ym) and np.max(np.abs(model_y - ym)) < 0.05, label
    (u_line,) = ax_u.get_lines()
    assert set(np.asarray(u_line.get_ydata(), dtype=float)) == {before, after}
    assert ax_u.get_xlabel() == "time (s)"
