"""The paper's published numbers and settings, in one place (cited, never computed).

Lim, Park & Moon's Section 5: the actuator limit U_MAX, El Centro's peak PGA_G, the design
box θ_e = THETA_E, the design matrix M_a (MA_DIAG, MA), the parameters of Fig. 3, and the
values of Tables 1-4 (PAPER), so that the book can show *paper*, *ours* and the difference.
Nothing here is used as an expected output of our own computations. This module imports
nothing from the package, so every other module may import it.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

__all__ = ["U_MAX", "PGA_G", "THETA_E", "MA_DIAG", "MA", "DELTA_MAX", "FIG3_THETA", "TABLE1_LOWER", "PAPER"]

#: The actuator's force limit u_max of (10), N ("maximum control force is about 700 N").
U_MAX = 700.0
#: Peak ground acceleration of the scaled El Centro record, g.
PGA_G = 0.112
#: The design box of Section 5: |θ_i| ≤ θ_e.
THETA_E = 0.4
#: Section 5's design matrix M_a = diag(5e5, 5e5, 5e5, 5e2, 5e2, 5e2), its diagonal (a hashable tuple).
MA_DIAG = (5e5, 5e5, 5e5, 5e2, 5e2, 5e2)
#: The same M_a as a read-only (6, 6) matrix.
MA = np.diag(MA_DIAG)
MA.setflags(write=False)
#: δ_max the paper reports for that design ("about 519").
DELTA_MAX = 519.0
#: θ of the paper's Fig. 3: stiffnesses +40 %, dampings −40 %.
FIG3_THETA = (0.4, 0.4, 0.4, -0.4, -0.4, -0.4)
#: θ̲ of Table 1.
TABLE1_LOWER = -0.99

PAPER = {
    # Table 1: bounds on θ_i (all equal) certified for M_a = μ_a I; μ_a = 0 is the gain-scheduled law
    "table1": {"mu_a": [0, 10, 50, 100, 500], "lower": [TABLE1_LOWER] * 5, "upper": [175, 169, 161, 158, 125]},
    # Table 2: δ_max for |θ_i| ≤ 0.4 and M_a = μ_a I
    "table2": {"mu_a": [0, 5e1, 5e2, 1e3, 5e3, 1e4, 5e4, 6e4],
               "delta_max": [0, 0.9, 1.1, 2.1, 4.2, 21.6, 88.3, 104.5]},
    # the design used in Section 5
    "design": {"Ma": list(MA_DIAG), "theta_e": THETA_E, "delta_max": DELTA_MAX},
    # Table 3: nominal peaks; drift d_i (cm), absolute acceleration (m/s²), stories 1-3
    "table3": {
        "No control": {"drift_cm": [1.34, 1.02, 0.60], "acc": [3.13, 4.75, 5.84]},
        "LQR": {"drift_cm": [0.88, 0.66, 0.35], "acc": [2.25, 3.24, 3.41]},
        "MBBC": {"drift_cm": [0.51, 0.47, 0.32], "acc": [1.64, 2.27, 3.20]},
        "SSMC": {"drift_cm": [0.52, 0.49, 0.33], "acc": [1.62, 2.27, 3.27]},
        "Proposed": {"drift_cm": [0.53, 0.48, 0.32], "acc": [1.60, 2.20, 3.17]},
    },
    # Table 4: peaks at θ_i = +0.4 and θ_i = -0.4 (all six parameters)
    "table4": {
        0.4: {"No control": {"drift_cm": [0.70, 0.57, 0.34], "acc": [2.11, 3.39, 4.64]},
              "SSMC": {"drift_cm": [0.31, 0.28, 0.20], "acc": [1.86, 1.91, 2.69]},
              "Proposed": {"drift_cm": [0.31, 0.28, 0.19], "acc": [1.82, 1.94, 2.64]}},
        -0.4: {"No control": {"drift_cm": [1.64, 1.34, 0.79], "acc": [2.82, 3.45, 4.63]},
               "SSMC": {"drift_cm": [1.05, 0.97, 0.61], "acc": [1.91, 2.37, 3.60]},
               "Proposed": {"drift_cm": [1.06, 0.97, 0.61], "acc": [2.01, 2.47, 3.59]}},
    },
}
