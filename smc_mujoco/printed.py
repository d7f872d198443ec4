"""The numbers and words the paper prints, in one place: the ledger, the figures and the design read them.

Nothing here is computed; each value cites where the paper prints it. Comparing a computed value
with one of these is what the ledger does.
"""

from __future__ import annotations

import math

PAPER_TITLE = "Invariant Sets in Sliding Mode Control Theory with Application to Servo Actuator System with Friction"

#: The paper's printed design numbers (Appendix A, Appendix B, Section 7 Eq. 35).
PAPER_DESIGNS: dict[str, dict[str, float]] = {
    "A": {
        "lam": 25.0,
        "e_per": math.pi / 3600,
        "delta": math.pi / 144,
        "beta": 1.25,
        "F_max": 20.84,
        "h": 32.55,
        "k": 42.0,
        "gamma": 141.0,
    },
    "B": {"lam": 25.0, "e2_max": 1.75, "v_max": 2.75, "F_max": 22.2, "h": 44.15, "k": 45.0},
    "C": {"lam": 25.0, "e_per": math.pi / 3600, "delta": math.pi / 144, "beta": 1.25, "k": 57.0, "gamma": 141.0},
}

#: The figures of the paper each scenario stands beside.
PAPER_FIGURES: dict[str, str] = {
    "A-origin": "Figs 2, 3, 4",
    "A-edge-pos": "Fig 5a",
    "A-edge-neg": "Fig 5b",
    "B-1": "Figs 6, 7a",
    "B-2": "Fig 7b",
    "B-3": "Fig 7c",
    "C-1": "Figs 8, 9",
}

#: Fig. 2b / 3b: the printed maxima of |e1| (rad) and |e2| (rad/s) for A-origin.
FIG_E1_MAX, FIG_E2_MAX = 1.5e-4, 6.5e-3
#: Fig. 6: B-1 tracks within this time, s.
TRACK_T = 0.12
#: Fig. 9: |u| stays within this bound, N m, after ``U_AFTER`` s (C-1).
U_BOUND, U_AFTER = 42.0, 0.05

#: The paper's number or statement in a few characters, for the tables.
PAPER_SHORT: dict[int, str] = {
    1: "h 32.55/44.15; k 42/45/57",
    2: "in Δδ for all t",
    3: "≤ 1.5e-4 rad, 6.5e-3 rad/s",
    4: "periodic orbit in Δδ",
    5: "Eq. 7-12 bounds",
    6: "in Ω, e → 0",
    7: "≤ 0.12 s",
    8: "in Δδ, no chatter",
    9: "|u| ≤ 42 N m",
    10: "k > 40.69 N m",
}
