"""Draw the book's favicon, _static/favicon.png: a three-story building on shaking ground.

Run from the repository root: ``python scripts/favicon.py``. The PNG is committed; rerun only
to change the picture.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "_static" / "favicon.png"


def main(out: Path = OUT, size_px: int = 64) -> Path:
    fig = plt.figure(figsize=(1, 1), dpi=size_px)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 1); ax.set_ylim(0, 1); ax.axis("off")
    ax.add_patch(Rectangle((0, 0), 1, 1, facecolor="#1f4e79"))             # background tile
    ax.add_patch(Rectangle((0.08, 0.06), 0.84, 0.1, facecolor="#f0a030"))  # the shaking ground
    for j in range(3):                                                    # columns and floor slabs
        y0 = 0.16 + j * 0.25
        ax.add_patch(Rectangle((0.24, y0), 0.06, 0.19, facecolor="w"))
        ax.add_patch(Rectangle((0.70, y0), 0.06, 0.19, facecolor="w"))
        ax.add_patch(Rectangle((0.18, y0 + 0.19), 0.64, 0.07, facecolor="w"))
    ax.plot([0.70, 0.34], [0.16, 0.35], color="#e04040", lw=3, solid_capstyle="butt")  # the brace
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=size_px, transparent=False)
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(main())
