"""The numbers the book prints, as printed: :func:`headline_numbers` and the settings it uses.

Every headline number of chapters 2-6 (Table 1's bounds, the slice's reach, the quadratic
stability radius, the paper's δ_max, the peaks of Tables 3-4), formatted to the digits that
hold on every machine and glued into the prose; tests/test_reproducible.py requires the same
text inside :func:`robsat_lib.experiments.another_machine`.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

from .certificates import largest_upper, symmetric_quadratic_radius
from .example import table3, table4
from .limits import WITNESS_GAINS, saturated_witness
from .records import record_forensics
from .theorem1 import paper_design, table1_bounds, table2_radius

__all__ = ["headline_numbers", "TABLE1_MUS", "SLICE", "SLICE_SEARCH"]

#: Table 1 as the book prints it (θ̲ = −0.99, Theorem 1's own LMIs, margin ≥ SEARCH_MARGIN).
TABLE1_MUS = (0.0, 10.0, 50.0, 100.0, 500.0)
#: The (θ1, θ4) slice of chapters 2-3: stiffness and damping of story 1.
SLICE = (0, 3)
SLICE_SEARCH = {"lower": -0.99, "upper_bracket": (1.0, 1e5), "rtol": 0.02}


def headline_numbers(table1_mus: tuple = TABLE1_MUS, tables34: bool = True) -> dict:
    """Every headline number of the book, as the text that the book prints (glued into its prose).

    Each value is formatted to the digits its computation makes meaningful: searched bounds rounded
    down to a power of ten (:func:`robsat_lib.reporting.format_bound`), δ_max of the paper's
    design to three (it moves by ~1e-4 between machines), Table 2's radius column (``t2_radius_<μ_a>``)
    to one (the direction of the smallest decision vector moves its third digit), peak responses to
    the paper's two decimals.
    Inside :func:`another_machine` every one of them must come out the same
    (tests/test_reproducible.py).

    Parameters
    ----------
    table1_mus : tuple of float
        The μ_a of the Table 1 rows to include (keys ``t1_mu<μ_a>``).
    tables34 : bool
        Include the peaks of Tables 3 and 4 under the paper's reading of the record (keys
        ``t3_<controller>_d<story>`` in cm and ``t3_<controller>_a<story>`` in m/s²; ``t4p_…`` for
        θ_i = +0.4, ``t4m_…`` for −0.4), the reading the forensics chooses and its worst error
        (``forensics_choice``, ``forensics_worst`` in %), and the story-1 drift ratio of each
        saturated witness (``witness_<reading>``).

    Returns
    -------
    dict of str
        {name: printed text}.
    """
    from ..reporting import format_bound, format_significant
    out = {}
    for mu, row in table1_bounds(tuple(map(float, table1_mus))).items():
        out[f"t1_mu{mu:g}"] = format_bound(row["reported"])
    out["slice_reach"] = format_bound(largest_upper(params=SLICE, relax=False, **SLICE_SEARCH)["reported"])
    out["qs_radius"] = format_bound(symmetric_quadratic_radius()["reported"])
    out["design_delta_max"] = format_significant(paper_design()["delta_max"], 3)
    for mu, (status, dmax) in table2_radius().items():
        out[f"t2_radius_{mu:g}"] = f"{status} {format_significant(dmax, 1)}"
    if tables34:
        fx = record_forensics()
        out["forensics_choice"] = fx["chosen"].label
        out["forensics_worst"] = f"{100 * next(r for r in fx['rows'] if r['selected'])['criterion']:.1f}"
        for reading in WITNESS_GAINS:
            out[f"witness_{reading}"] = f"{saturated_witness(reading)['ratio']:.2f}"
        key = lambda name: name.lower().replace(" ", "")
        for prefix, table in (("t3", table3()), ("t4p", table4()[0.4]), ("t4m", table4()[-0.4])):
            for name, peaks in table.items():
                for j in range(3):
                    out[f"{prefix}_{key(name)}_d{j + 1}"] = f"{peaks['drift_cm'][j]:.2f}"
                    out[f"{prefix}_{key(name)}_a{j + 1}"] = f"{peaks['acc'][j]:.2f}"
    return out
