"""One colour scheme for every output: the figures (matplotlib) and the recordings (rerun).

The palette is Okabe and Ito's eight colours, chosen to stay distinct under the common forms of
colour blindness. It is split in two families so that a set is never mistaken for a run:

* the invariant sets take the light hues (orange, sky blue, bluish green, reddish purple), drawn as
  outlines over a translucent fill; Theta's outline is dashed, since it shares edges with Omega
  (Theta is one half of Omega for e(0) on Omega's face);
* the engines take the dark ones (black, blue, vermillion), drawn as lines that also differ in
  dash pattern and width: the ODE (the reference the others are checked against) thin, solid and
  on top, MuJoCo below it, wider, dashed or dash-dotted, so that a trace that coincides with the
  ODE still shows around it;
* neutral greys for the rest: the reference x_d, v_d, the switching line s = 0, guides.

On the rerun viewer's dark background the palette's black becomes white (:data:`INK_ON_DARK`),
the usual exchange for Okabe-Ito on dark backgrounds; rerun draws no dash patterns, so there
the width and the drawing order carry the distinction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

#: Okabe and Ito's palette, ``#rrggbb``.
OKABE_ITO: dict[str, str] = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky blue": "#56B4E9",
    "bluish green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish purple": "#CC79A7",
}

#: The palette's black as drawn on a dark background (the rerun viewer).
INK_ON_DARK = "#F0F0F0"

#: The reference x_d, v_d (Eq. 29): a neutral grey outside both families.
REFERENCE_COLOR = "#999999"

#: Sets: colour of the outline and fill by set name.
SET_COLORS: dict[str, str] = {
    "Theta": OKABE_ITO["orange"],
    "Gamma": OKABE_ITO["sky blue"],
    "Delta": OKABE_ITO["bluish green"],
    "Omega": OKABE_ITO["reddish purple"],
}
#: Sets: matplotlib line style of the outline by set name.
SET_DASHES: dict[str, str] = {"Theta": "--", "Gamma": "-", "Delta": "-", "Omega": "-"}
#: Sets: outline width, points; Theta's is narrower and drawn on top, so that where it runs along
#: Omega's edge both colours show (the viewer has no dashes).
SET_WIDTHS: dict[str, float] = {"Theta": 1.6, "Gamma": 2.0, "Delta": 2.0, "Omega": 3.0}
#: Opacity of a set's fill (nested sets stay readable where their edges coincide).
SET_FILL_ALPHA = 0.10


@dataclass(frozen=True)
class RunStyle:
    """How one run (an engine, a friction mode) is drawn.

    Attributes:
        color: ``#rrggbb`` on a light background (figures).
        dash: matplotlib line style (``"-"``, ``"--"``, ``"-."``, ``":"`` or an (offset, on-off) pattern).
        width: line width, points.
        order: drawing order among the runs (higher on top).
    """

    color: str
    dash: str | tuple[int, tuple[int, ...]]
    width: float
    order: int

    def color_on_dark(self) -> str:
        """The colour on a dark background: the palette's black becomes :data:`INK_ON_DARK`."""
        return INK_ON_DARK if self.color == OKABE_ITO["black"] else self.color


#: The runs of ``paper`` by label: the ODE thin and on top, the two MuJoCo friction modes under it,
#: each wider than the one above, so that where all three coincide each still shows at the edges.
ENGINE_STYLES: dict[str, RunStyle] = {
    "ode": RunStyle(OKABE_ITO["black"], "-", 1.0, 3),
    "mujoco/callback": RunStyle(OKABE_ITO["blue"], "--", 2.2, 2),
    "mujoco/native": RunStyle(OKABE_ITO["vermillion"], "-.", 3.4, 1),
}

#: Other runs (friction modes, several runs of one engine) take these in turn: the engine family's
#: colours again, with dash patterns that no run above uses.
EXTRA_STYLES: tuple[RunStyle, ...] = (
    RunStyle(OKABE_ITO["blue"], ":", 1.8, 2),
    RunStyle(OKABE_ITO["vermillion"], ":", 1.8, 1),
    RunStyle(OKABE_ITO["black"], ":", 1.4, 3),
    RunStyle(OKABE_ITO["blue"], (0, (5, 1, 1, 1, 1, 1)), 1.8, 2),
    RunStyle(OKABE_ITO["vermillion"], (0, (5, 1, 1, 1, 1, 1)), 1.8, 1),
)


def run_styles(labels: Sequence[str]) -> dict[str, RunStyle]:
    """The style of each run label: :data:`ENGINE_STYLES` by name, the others :data:`EXTRA_STYLES` in turn.

    Args:
        labels: run labels (``"ode"``, ``"mujoco/callback"``, ...), distinct.

    Returns:
        ``{label: RunStyle}`` in the order of ``labels``.
    """
    out: dict[str, RunStyle] = {}
    extra = 0
    for lab in labels:
        if lab in ENGINE_STYLES:
            out[lab] = ENGINE_STYLES[lab]
        else:
            out[lab] = EXTRA_STYLES[extra % len(EXTRA_STYLES)]
            extra += 1
    return out


def rgb(color: str) -> tuple[int, int, int]:
    """An (r, g, b) tuple of 0-255 integers (what rerun takes).

    Args:
        color: ``#rrggbb``.
    """
    h = color.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)
