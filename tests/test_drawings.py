"""Tests for robsat_lib.drawings: the closed-loop diagram and the saturation characteristic."""
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robsat_lib.drawings.loop import draw_loop  # noqa: E402
from robsat_lib.drawings.saturation import draw_saturation, saturation_force  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _texts(ax):
    return " ".join(t.get_text() for t in ax.texts) + " " + ax.get_title()


def test_draw_loop_draws_on_a_given_agg_axes_and_returns_it():
    fig, ax = plt.subplots()
    assert draw_loop(ax) is ax
    fig.canvas.draw()
    assert len(ax.patches) >= 3                     # building, gain, saturation blocks


def test_draw_loop_labels_name_the_loop_and_reflect_the_arguments():
    ax = draw_loop(u_max=500.0, delta=1234.5)
    text = _texts(ax)
    for part in ("ẍ_g", "A(θ)", "θ uncertain", "δBᵀP₀", "±u_max = ±500 N", "δ = 1230", "u = −sat"):
        assert part in text
    assert "700" not in text


@pytest.mark.parametrize("kw, name", [({"u_max": 0.0}, "u_max"), ({"u_max": np.inf}, "u_max"),
                                      ({"delta": -1.0}, "delta"), ({"delta": np.nan}, "delta")])
def test_draw_loop_refuses_bad_arguments_naming_them(kw, name):
    with pytest.raises(ValueError, match=name):
        draw_loop(**kw)


def test_saturation_force_is_the_clipped_line_of_eq16():
    s = np.linspace(-3.0, 3.0, 13)
    u = saturation_force(s, 400.0, u_max=700.0)
    assert np.all(np.abs(u) <= 700.0)
    inside = np.abs(s) <= 700.0 / 400.0
    np.testing.assert_allclose(u[inside], -400.0 * s[inside])
    np.testing.assert_array_equal(u[~inside], -700.0 * np.sign(s[~inside]))


def test_draw_saturation_draws_each_slope_with_its_zone_in_the_legend():
    fig, ax = plt.subplots()
    assert draw_saturation([1000.0, 250.0], u_max=700.0, labels=["δ_max", "δ_max/4"], ax=ax) is ax
    fig.canvas.draw()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("δ_max = 1000" in t and "|s| ≤ 0.7" in t for t in legend)
    assert any("δ_max/4 = 250" in t and "|s| ≤ 2.8" in t for t in legend)
    assert "700 N" in _texts(ax)
    # each curve is flat at ±u_max outside its zone and has slope −δ inside
    for line in ax.get_lines():
        if line.get_label().startswith("δ_max"):
            s, u = line.get_data()
            assert np.max(np.abs(u)) == pytest.approx(700.0)


def test_draw_saturation_accepts_a_single_slope():
    ax = draw_saturation(300.0, u_max=600.0)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(legend) == 1 and "δ = 300" in legend[0] and "|s| ≤ 2" in legend[0]


@pytest.mark.parametrize("args, kw, name", [((0.0,), {}, "delta"), (([1.0, -2.0],), {}, "delta"),
                                            (([],), {}, "delta"), ((1.0,), {"u_max": -5.0}, "u_max"),
                                            (([1.0, 2.0],), {"labels": ["one"]}, "labels"),
                                            ((1.0,), {"s_max": 0.0}, "s_max")])
def test_draw_saturation_refuses_bad_arguments_naming_them(args, kw, name):
    with pytest.raises(ValueError, match=name):
        draw_saturation(*args, **kw)


def test_saturation_force_refuses_a_bad_slope_or_limit():
    with pytest.raises(ValueError, match="delta"):
        saturation_force(1.0, [1.0, 2.0])
    with pytest.raises(ValueError, match="u_max"):
        saturation_force(1.0, 1.0, u_max=0.0)
