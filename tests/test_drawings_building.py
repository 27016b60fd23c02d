"""The drawing of the building (robsat_lib.drawings.building): it draws, and it says what the model says."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import robsat_lib as rs  # noqa: E402
from robsat_lib.drawings.building import draw_building, story_values  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _texts(ax):
    return " ".join(t.get_text() for t in ax.texts)


def test_draws_the_paper_building_onto_given_axes():
    fig, ax = plt.subplots()
    out = draw_building(rs.three_story(), ax=ax)
    assert out is ax
    fig.canvas.draw()                                   # renders without error on Agg
    text = _texts(ax)
    assert text.count("1000 kg") == 3 and text.count("980 kN/m") == 3 and text.count("1.407 kN·s/m") == 3
    for j in (1, 2, 3):
        assert f"$x_{j}$" in text and f"$m_{j}$" in text and f"$k_{j}$" in text and f"$c_{j}$" in text
    assert "700 N" in text and r"\ddot x_g" in text and "actuator" in text


def test_default_is_the_paper_building_on_a_new_figure():
    ax = draw_building()
    assert isinstance(ax, matplotlib.axes.Axes)
    assert "980 kN/m" in _texts(ax)


def test_labels_come_from_the_model():
    b = rs.shear_building([1000.0, 1100.0, 1200.0], [980e3, 900e3, 800e3], [1407.0, 1300.0, 1250.0])
    v = story_values(b)
    assert np.allclose(v["stiffnesses"], [980e3, 900e3, 800e3], rtol=1e-12)
    assert np.allclose(v["dampings"], [1407.0, 1300.0, 1250.0], rtol=1e-12)
    assert v["actuator_story"] == 1
    text = _texts(draw_building(b, u_max=500.0, pga_g=None))
    for label in ("1100 kg", "1200 kg", "900 kN/m", "800 kN/m", "1.3 kN·s/m", "1.25 kN·s/m", "500 N"):
        assert label in text
    assert "peak" not in text


def test_the_brace_sits_in_the_actuated_story():
    b = rs.shear_building([1000.0] * 2, [1e6] * 2, [1e3] * 2, actuator_story=2)
    assert story_values(b)["actuator_story"] == 2
    draw_building(b)


@pytest.mark.parametrize("kwargs, name", [
    ({"system": "three_story"}, "system"),
    ({"system": rs.three_story().restrict((0, 3))}, "system"),
    ({"ax": "not an axes"}, "ax"),
    ({"u_max": -1.0}, "u_max"),
    ({"u_max": float("nan")}, "u_max"),
    ({"pga_g": 0.0}, "pga_g"),
    ({"fontsize": "big"}, "fontsize"),
])
def test_bad_arguments_raise_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=name):
        draw_building(**kwargs)
