"""The El Centro forensics: readings, the criterion, the choice and PAPER_READING."""
import numpy as np
import pytest
from scipy import signal

import robsat_lib as rs
from robsat_lib import experiments as ex
from robsat_lib.ground import PAPER_READING
from robsat_lib.paper import PAPER

PEAKS = ("d1", "d2", "d3", "a1", "a2", "a3")
TABLE3 = PAPER["table3"]["No control"]
PAPER_PEAKS = dict(zip(PEAKS, [*TABLE3["drift_cm"], *TABLE3["acc"]]))


@pytest.fixture(scope="module")
def forensics():
    return ex.record_forensics()


def _g_twins(a, b):
    return a.record == b.record and a.scaling == b.scaling and a.quoted_pga_g == b.quoted_pga_g \
        and a.dt == b.dt and a.interpolation == b.interpolation


def test_paper_reading_is_the_chosen_reading(forensics):
    assert ex.chosen_reading().kwargs == PAPER_READING
    assert forensics["chosen"] == ex.Reading(**PAPER_READING)
    np.testing.assert_array_equal(ex.chosen_reading().motion().ag, rs.el_centro(0.112, **PAPER_READING).ag)


def test_one_row_per_reading_sorted_by_the_criterion_and_one_selected(forensics):
    rows = forensics["rows"]
    assert sorted(r["label"] for r in rows) == sorted(r.label for r in ex.READINGS)
    assert len({r.label for r in ex.READINGS}) == len(ex.READINGS)
    crit = [r["criterion"] for r in rows]
    assert crit == sorted(crit)
    assert [r["label"] for r in rows if r["selected"]] == [forensics["chosen"].label]


def test_criterion_is_the_largest_relative_error_of_the_six_peaks(forensics):
    for row in forensics["rows"]:
        errs = [(row[k] - PAPER_PEAKS[k]) / PAPER_PEAKS[k] for k in PEAKS]
        np.testing.assert_allclose([row[f"err_{k}"] for k in PEAKS], errs, rtol=1e-12, atol=1e-15)
        assert row["criterion"] == pytest.approx(max(map(abs, errs)), rel=1e-12)
        # the maximum is attained by one of the six, so it is no smaller than any of them
        assert all(row["criterion"] >= abs(e) - 1e-15 for e in errs)


def test_chosen_reading_beats_every_other_and_ties_only_with_its_g_twin(forensics):
    chosen = forensics["chosen"]
    by_label = {r["label"]: r for r in forensics["rows"]}
    c = by_label[chosen.label]["criterion"]
    for reading in ex.READINGS:
        if reading == chosen:
            continue
        other = by_label[reading.label]["criterion"]
        if _g_twins(reading, chosen):          # 0.034 % on every peak: inside the tie band, lost on simplicity
            assert abs(other - c) < ex.TIE_TOL and reading.simplicity > chosen.simplicity
        else:
            assert other > c


def test_tie_band_prefers_standard_g_even_when_9_81_scores_lower():
    # Chopra scaled to its own peak misses low, so g = 9.81 (every peak × 1.00034) scores slightly better
    std = ex.Reading("chopra")
    alt = ex.Reading("chopra", g=ex.G_ALTERNATIVE)
    f = ex.record_forensics((alt, std))
    crit = {r["label"]: r["criterion"] for r in f["rows"]}
    assert crit[alt.label] < crit[std.label] < crit[alt.label] + ex.TIE_TOL
    assert f["chosen"] == std


def test_chosen_peaks_agree_with_lsim(forensics):
    # an independent integrator (scipy's lsim, linear input between samples) on the simulator's 1 ms grid
    system = rs.three_story()
    motion = forensics["chosen"].motion()
    n = system.n
    C = np.vstack([system.drift_matrix(), system.abs_acc_matrices()[0]])
    sysc = signal.StateSpace(system.A0, system.E.reshape(n, 1), C, np.zeros((C.shape[0], 1)))
    t = np.arange(int(round(motion.duration / 1e-3)) + 1) * 1e-3
    _, y, _ = signal.lsim(sysc, np.interp(t, motion.t, motion.ag), t)
    ours = np.max(np.abs(y), axis=0) * np.array([100, 100, 100, 1, 1, 1])
    row = next(r for r in forensics["rows"] if r["selected"])
    np.testing.assert_allclose([row[k] for k in PEAKS], ours, rtol=1e-6)


def test_every_choice_is_tried_against_the_chosen_reading(forensics):
    chosen = forensics["chosen"]
    tried = set(ex.READINGS)
    for name, options in ex.FREE_CHOICES.items():
        assert chosen.choices[name] in options
    for r in ex.neighbours(chosen):
        assert r in tried
    # each option of each choice appears in a neighbour (Chopra has no EW: that one is PEER's)
    seen = {name: {r.choices[name] for r in [chosen, *ex.neighbours(chosen)]} for name in ex.FREE_CHOICES}
    assert seen == {name: set(options) for name, options in ex.FREE_CHOICES.items()}


def test_free_choices_are_counted():
    fc = ex.free_choices()
    assert fc["choices"] == len(ex.FREE_CHOICES) == 5
    assert fc["options"] == {"digitisation": 3, "component": 2, "scaling": 4, "g": 2, "interpolation": 2}
    # 3 digitisations × 2 components, less Chopra's missing EW, × 4 scalings × 2 g × 2 interpolations
    assert fc["combinations"] == (3 * 2 - 1) * 4 * 2 * 2
    assert fc["tried"] == len(ex.READINGS) < fc["combinations"]


def test_each_row_reports_the_motion_it_ran(forensics):
    for reading, row in ((r, next(x for x in forensics["rows"] if x["label"] == r.label)) for r in ex.READINGS):
        m = reading.motion()
        assert row["n_samples"] == m.ag.size and row["duration_s"] == pytest.approx(m.duration)
        assert row["pga_eff_g"] == pytest.approx(m.pga / reading.g, rel=1e-14)
        if reading.scaling == "peak":
            assert row["pga_eff_g"] == pytest.approx(0.112, rel=1e-14)


def test_margins_are_to_readings_that_differ_in_more_than_g(forensics):
    c = {r["label"]: r["criterion"] for r in forensics["rows"]}
    chosen = forensics["chosen"]
    for name in ("runner_up", "next_distinct"):
        other = forensics[name]
        assert not _g_twins(other, chosen)
        assert forensics[f"{name}_margin"] == pytest.approx(c[other.label] - c[chosen.label], abs=1e-15)
        assert forensics[f"{name}_margin"] > 0
    assert forensics["next_distinct_margin"] >= forensics["runner_up_margin"]


@pytest.mark.parametrize("args, word", [(("peer", "quoted"), "quoted_pga_g"), (("peer", "peak", 0.319), "quoted_pga_g"),
                                        (("kobe",), "record"), (("peer", "own"), "scaling"),
                                        (("peer", "peak", None, rs.G, None, "cubic"), "interpolation")])
def test_a_bad_reading_is_refused_where_it_is_written(args, word):
    with pytest.raises(ValueError, match=word):
        ex.Reading(*args)


def test_reading_kwargs_are_el_centros():
    assert ex.Reading("peer", "quoted", 0.319, dt=0.02).kwargs == {
        "record": "peer", "scaling": "quoted", "quoted_pga_g": 0.319, "g": rs.G, "dt": 0.02,
        "interpolation": "linear"}
