"""Every headline number of the book comes out the same on "another machine".

Another CPU picks another BLAS kernel and changes the last digits of every floating-point
result; a printed number is a result only if it survives that. We simulate it on this machine
(:func:`robsat_lib.experiments.another_machine`): the building's m, k, c changed by a relative
1e-10 (two sign patterns), and Clarabel run with tighter tolerances. The text the book prints
for each headline number (:func:`robsat_lib.experiments.headline_numbers`, the values glued into
its prose) must not change.
"""
import pytest

from robsat_lib import experiments as ex
from robsat_lib.reporting import floor_decade, floor_significant, format_bound

# Table 1's μ_a > 0 rows pose one and the same conic problem (M_a is normalised: homogeneity),
# so μ_a = 10 stands for all of them here.
MUS = (0.0, 10.0)
MACHINES = {
    "data +-1e-10 (signs 0)": dict(relative=1e-10, seed=0),
    "data +-1e-10 (signs 1)": dict(relative=1e-10, seed=1),
    "tighter Clarabel tolerances": dict(relative=0.0, tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9),
}


@pytest.fixture(scope="module")
def printed_here():
    return ex.headline_numbers(table1_mus=MUS)


def _printed_on(machine):
    with ex.another_machine(**MACHINES[machine]):
        return ex.headline_numbers(table1_mus=MUS)


def _assert_same(here, there, machine):
    assert there.keys() == here.keys()
    changed = {k: (here[k], there[k]) for k in here if there[k] != here[k]}
    assert not changed, f"printed differently on {machine}: {changed}"


# one class per machine: pytest-xdist's --dist loadscope then spreads them over the workers
class TestDataPerturbedSigns0:
    def test_headline_numbers_print_the_same(self, printed_here):
        machine = "data +-1e-10 (signs 0)"
        _assert_same(printed_here, _printed_on(machine), machine)


class TestDataPerturbedSigns1:
    def test_headline_numbers_print_the_same(self, printed_here):
        machine = "data +-1e-10 (signs 1)"
        _assert_same(printed_here, _printed_on(machine), machine)


class TestTighterClarabelTolerances:
    def test_headline_numbers_print_the_same(self, printed_here):
        machine = "tighter Clarabel tolerances"
        _assert_same(printed_here, _printed_on(machine), machine)


def test_the_headline_numbers_are_real_results(printed_here):
    """Not a table of 'none': the searches certified something, the design has a finite δ_max."""
    for key in ("t1_mu0", "t1_mu10", "slice_reach", "qs_radius"):
        assert printed_here[key] != "none", key
        assert float(printed_here[key]) > 0
    assert 0 < float("".join(printed_here["design_delta_max"].split())) < float("inf")


def test_another_machine_really_changes_the_data():
    nominal = ex.current_building()
    with ex.another_machine(relative=1e-10, seed=0):
        other = ex.current_building()
    assert other is not nominal
    rel = abs(other.A0 - nominal.A0).max() / abs(nominal.A0).max()
    assert 1e-11 < rel < 1e-9
    assert ex.current_building() is nominal


@pytest.mark.parametrize("x, digits, expected", [(189.07, 1, 100.0), (5.41, 1, 5.0), (26.4, 2, 26.0),
                                                 (0.3, 1, 0.3), (0.0183, 1, 0.01), (9.99, 1, 9.0)])
def test_floor_significant_rounds_down(x, digits, expected):
    assert floor_significant(x, digits) == pytest.approx(expected, rel=1e-12)
    assert floor_significant(x, digits) <= x * (1 + 1e-9)


@pytest.mark.parametrize("x, expected", [(189.07, 100.0), (5.31, 1.0), (4.99, 1.0), (0.0183, 0.01), (1000.0, 1000.0)])
def test_floor_decade_is_the_power_of_ten_below(x, expected):
    assert floor_decade(x) == pytest.approx(expected, rel=1e-12) and floor_decade(x) <= x


def test_format_bound_prints_no_noise_digits():
    assert format_bound(189.07) == "100" and format_bound(5.41) == "1" and format_bound(0.0183) == "0.01"
    assert format_bound(189.07, digits=2) == "180"
    assert format_bound(float("nan")) == "none"
