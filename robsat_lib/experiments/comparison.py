"""Paper-versus-ours tables: the published numbers beside ours, with the differences.

Formatting only, no computation and no cache: :func:`compare` for one sequence (chapters 1
and 5), :func:`paper_vs_ours` for the peak responses of Tables 3-4 and :func:`reduction_ratios`
for the same peaks relative to no control (chapter 6).

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

__all__ = ["compare", "paper_vs_ours", "reduction_ratios"]


def compare(ours, paper, label: str = "", digits: int = 2):
    """A pandas table of paper, ours, difference and relative difference (%) for matching sequences."""
    import pandas as pd
    ours = np.asarray(ours, dtype=float)
    paper = np.asarray(paper, dtype=float)
    if ours.shape != paper.shape:
        raise ValueError(f"ours has shape {ours.shape} but paper has shape {paper.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(paper != 0, 100 * (ours - paper) / paper, np.nan)
    df = pd.DataFrame({"paper": paper, "ours": ours.round(digits + 1), "difference": (ours - paper).round(digits + 1),
                       "difference (%)": rel.round(1)})
    if label:
        df.index.name = label
    return df


def paper_vs_ours(ours: dict, paper: dict) -> "pd.DataFrame":
    """One table of paper / ours / difference (%) per (controller, story), drift (cm) and acceleration (m/s²).

    ``ours`` and ``paper`` map a controller name to {"drift_cm": (3,), "acc": (3,)}; the
    controllers of ``paper`` are shown, in its order.
    """
    import pandas as pd
    rows = []
    for name, p in paper.items():
        o = ours[name]
        for j in range(len(p["drift_cm"])):
            rows.append({"controller": name, "story": j + 1,
                         "d paper (cm)": p["drift_cm"][j], "d ours (cm)": o["drift_cm"][j],
                         "d diff (%)": 100 * (o["drift_cm"][j] / p["drift_cm"][j] - 1),
                         "acc paper (m/s²)": p["acc"][j], "acc ours (m/s²)": o["acc"][j],
                         "acc diff (%)": 100 * (o["acc"][j] / p["acc"][j] - 1)})
    return pd.DataFrame(rows).set_index(["controller", "story"])


def reduction_ratios(ours: dict, paper: dict, baseline: str = "No control") -> "pd.DataFrame":
    """Each controller's peaks divided by the uncontrolled ones, paper beside ours, per (controller, story).

    ``ours`` and ``paper`` map a controller name to {"drift_cm": (3,), "acc": (3,)} and both hold
    ``baseline``. Columns: ``d/d0 paper``, ``d/d0 ours``, ``d/d0 diff`` (ours − paper) and the same for
    the absolute accelerations (``a/a0 …``); a ratio of 0.4 is a 60 % reduction.
    """
    import pandas as pd
    if baseline not in ours or baseline not in paper:
        raise ValueError(f"baseline {baseline!r} must be a controller of both tables")
    rows = []
    for name, p in paper.items():
        if name == baseline:
            continue
        o = ours[name]
        for j in range(len(p["drift_cm"])):
            row = {"controller": name, "story": j + 1}
            for q, tag in (("drift_cm", "d/d0"), ("acc", "a/a0")):
                rp = p[q][j] / paper[baseline][q][j]
                ro = o[q][j] / ours[baseline][q][j]
                row.update({f"{tag} paper": rp, f"{tag} ours": ro, f"{tag} diff": ro - rp})
            rows.append(row)
    return pd.DataFrame(rows).set_index(["controller", "story"])
