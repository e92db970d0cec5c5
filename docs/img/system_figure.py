"""Draw docs/img/system.png, the system of the paper in one figure.

    .venv/bin/python docs/img/system_figure.py

Alice watches a Markov source; Bob pulls its state on a goal-oriented schedule
(``σ(s)`` steps after receiving ``s``); Eve sees only *when* the pulls happen.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

OUT = Path(__file__).with_name("system.png")


def box(ax, x, y, w, h, title, body, color):
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                fc=color, ec="0.25", lw=1.2))
    ax.text(x + w / 2, y + h - 0.16, title, ha="center", va="top", fontsize=11,
            fontweight="bold")
    ax.text(x + w / 2, y + h / 2 - 0.14, body, ha="center", va="center", fontsize=8.5)


def arrow(ax, a, b, text="", dy=0.12, style="-|>", ls="-", color="0.2"):
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle=style, mutation_scale=14, lw=1.4,
                                 ls=ls, color=color))
    if text:
        ax.text((a[0] + b[0]) / 2, (a[1] + b[1]) / 2 + dy, text, ha="center", va="bottom",
                fontsize=8.5, color=color)


def main() -> Path:
    fig, ax = plt.subplots(figsize=(9, 4.2))
    ax.set_xlim(0, 9)
    ax.set_ylim(0, 4.2)
    ax.axis("off")

    box(ax, 0.2, 2.4, 2.3, 1.5, "Alice", "observes a Markov chain\n$s(n+1) \\sim P[s(n), \\cdot]$,"
        "\n$s(0) \\sim \\mu_0$", "#dbe9f6")
    box(ax, 6.3, 2.4, 2.5, 1.5, "Bob", "pulls $\\sigma(s)$ steps after\nreceiving $s$ "
        "(MPI, PP or ADE);\nestimates $\\hat s(n)$, pays $\\beta$", "#e2f0d9")
    box(ax, 3.3, 0.15, 2.4, 1.45, "Eve", "sees only the pull times\n"
        "$y(0), \\dots, y(n)$; smooths exactly:\n$\\varphi_E(n; d)$, leakage $L_E(n; D)$",
        "#fbe2d5")

    arrow(ax, (6.3, 3.35), (2.5, 3.35), "pull request at step $n$")
    arrow(ax, (2.5, 2.85), (6.3, 2.85), "state $s(n)$ (content encrypted)", dy=-0.32)
    arrow(ax, (5.9, 2.8), (5.3, 1.65), ls="--", color="#b24a1a")
    ax.text(5.75, 2.05, "Eve taps the link:\nonly the timing of\nthe traffic is visible", ha="left",
            va="center", fontsize=8.5, color="#b24a1a")

    # a pull pattern: what Eve observes
    xs = [0, 2, 3, 6, 7, 9, 12]
    x0, scale, y0 = 6.25, 0.19, 0.75
    ax.plot([x0, x0 + 13 * scale], [y0, y0], color="0.4", lw=1)
    for k in range(14):
        ax.plot([x0 + k * scale] * 2, [y0 - 0.04, y0 + 0.04], color="0.6", lw=0.8)
    for t in xs:
        ax.plot([x0 + t * scale] * 2, [y0, y0 + 0.45], color="#b24a1a", lw=2)
    ax.text(x0 + 6.5 * scale, y0 - 0.12, "pull pattern $y(n)$ (step $n$ →)", ha="center",
            va="top", fontsize=8.5)
    arrow(ax, (x0 - 0.05, y0 + 0.2), (5.72, 0.9), style="-|>", color="#b24a1a")

    fig.savefig(OUT, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return OUT


if __name__ == "__main__":
    print(main())
