"""Each table and figure of the paper as a cached function: orchestration only, one module per part of the book.

The mathematics lives where it belongs (:mod:`robsat_lib.building`, :mod:`robsat_lib.stability`,
:mod:`robsat_lib.synthesis`, :mod:`robsat_lib.simulate`); the paper's published values and
settings in :mod:`robsat_lib.paper`; the disk cache in :mod:`robsat_lib.cache`. What stays here
runs them on the building of Section 5 for each chapter, caches the results, and formats the
numbers the book prints:

- :mod:`.machine` — the building every experiment runs on (:func:`current_building`),
  :func:`another_machine`, the response without control (every chapter);
- :mod:`.comparison` — the paper-versus-ours tables (chapters 1, 5, 6);
- :mod:`.certificates` — slices, certificates and box searches (chapters 2-4);
- :mod:`.theorem1` — the design, Tables 1-2, Fig. 4 (chapter 5);
- :mod:`.example` — the controllers, Tables 3-4, Figs. 2-3 and 5, robust stability (chapter 6);
- :mod:`.records` — which El Centro reading the paper used: :func:`record_forensics`,
  :func:`chosen_reading` (chapter 6);
- :mod:`.limits` — every controller between the non-causal limit and the best saturated law (:func:`drift_limits`);
- :mod:`.headline` — :func:`headline_numbers`, every number the book prints, as printed.

The notebooks call them as ``from robsat_lib import experiments as ex; ex.<name>``: every public
name of the modules is re-exported here.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

from ..cache import cached, clear_cache
from ..paper import FIG3_THETA, MA_DIAG, PAPER, PGA_G, THETA_E, U_MAX
from . import certificates, comparison, example, headline, limits, machine, records, theorem1
from .certificates import (aqs_lyapunov, energy_eps, energy_lyapunov, largest_upper, multiconvexity_formulations,
                           multiconvexity_report, rank_one_factors, search_summary, slice_system,
                           symmetric_quadratic_radius)
from .comparison import compare, paper_vs_ours, reduction_ratios
from .example import (TABLE4_THETA_READINGS, boundary_sensitivity, example_controllers, fig5_forces, histories,
                      lyapunov_trace, lyapunov_values, monte_carlo, outside_box, peak_table, pointwise_conditions,
                      table3, table4, table4_readings)
from .headline import SLICE, SLICE_SEARCH, TABLE1_MUS, headline_numbers
from .limits import LIMIT_CONTROLLERS, WITNESS_GAINS, drift_limits, limits_table, reading_key, saturated_witness
from .machine import another_machine, current_building, uncontrolled_peaks
from .records import (DECIMATED_DT, FREE_CHOICES, G_ALTERNATIVE, QUOTED_PGAS, READINGS, TIE_TOL, Reading,
                      NAMED_READINGS, chosen_reading, free_choices, neighbours, record_forensics,
                      record_motion)
from .theorem1 import design, fig4_curve, paper_design, table1_bounds, table2_delta, table2_radius

_building = current_building  # the name before the split into a package; use current_building

__all__ = ["cached", "clear_cache", "FIG3_THETA", "MA_DIAG", "PAPER", "PGA_G", "THETA_E", "U_MAX",
           *machine.__all__, *comparison.__all__, *certificates.__all__, *theorem1.__all__, *example.__all__,
           *headline.__all__, *records.__all__, *limits.__all__]
