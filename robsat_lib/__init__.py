"""robsat_lib: the tested library behind the robust saturation control book.

Reproduces Lim, Park & Moon, *Robust saturation controller for linear time-invariant
system with structured real parameter uncertainties*: the building model (28)-(29),
the El Centro record, an exact-discretisation simulator, comparison controllers,
and the LMI machinery of Sections 2-4.
"""
from .building import AffineSystem, shear_building, three_story, modal_frequencies_hz, check_box
from .ground import G, GroundMotion, el_centro, read_at2
from .simulate import Response, simulate, DivergenceWarning
from .controllers import FeedbackLaw

__all__ = [
    "AffineSystem", "shear_building", "three_story", "modal_frequencies_hz", "check_box",
    "G", "GroundMotion", "el_centro", "read_at2",
    "Response", "simulate", "DivergenceWarning", "FeedbackLaw",
]

from .controllers import (ControllerDesign, energy_weight, LQR, BangBang, MBBC, SSMC,  # noqa: E402
                          sliding_surface, comparison_controllers)
__all__ += ["ControllerDesign", "energy_weight", "LQR", "BangBang", "MBBC", "SSMC",
            "sliding_surface", "comparison_controllers"]

from .stability import (Certificate, quadratic_stability, aqs, check_certificate, largest_box,  # noqa: E402
                        BoxSearch, LMIProblem, get_problem)
from .synthesis import (Theorem1Design, theorem1, delta_max, gain_scheduled_law, delta_max_table,  # noqa: E402
                        bounds_table, PAPER_MA)
__all__ += ["Certificate", "quadratic_stability", "aqs", "check_certificate", "largest_box", "BoxSearch",
            "LMIProblem", "get_problem", "Theorem1Design", "theorem1", "delta_max", "gain_scheduled_law",
            "delta_max_table", "bounds_table", "PAPER_MA"]

from .limits import DriftBound, SaturatedSearch, noncausal_drift_bound, best_saturated_feedback  # noqa: E402
__all__ += ["DriftBound", "SaturatedSearch", "noncausal_drift_bound", "best_saturated_feedback"]

from . import lab  # noqa: E402  (the interactive lab; ipywidgets is imported only when a Lab is built)
__all__ += ["lab"]
