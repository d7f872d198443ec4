"""The paper's seven scenarios (Figs. 2-9) and the type that describes any closed-loop run.

All use s = e2 + 25 e1, the reference of Eq. 29 (x_d(0) = v_d(0) = 0, so x(0) = e1(0) and
v(0) = e2(0)), the Table 1 nominal plant and T = 5 s unless overridden. A scenario of one's own may
track another reference (:mod:`smc_mujoco.servo.references`: a sine or a recorded profile).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from smc_mujoco.errors import UsageError, require_choice, require_finite, require_positive
from smc_mujoco.printed import PAPER_DESIGNS
from smc_mujoco.servo.names import DISCRETIZATIONS, IMPLICIT_LAWS, LAWS
from smc_mujoco.servo.params import NOMINAL, ServoParams, UncertaintyBox
from smc_mujoco.servo.references import PaperReference, ProfileReference, Reference, ShiftedReference, SineReference


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: plant, controller, initial error and horizon.

    Attributes:
        name: scenario name (one of :data:`SCENARIOS` or a user's own).
        case: the paper's design case whose sets apply ("A", "B", "C"), or "" for none.
        plant: servo parameters.
        law: "sgn", "atan", "sat" or "tanh".
        k: gain, N m (> 0).
        gamma: slope of the smooth laws, s/rad (> 0; ignored by sgn).
        lam: slope lambda of s = e2 + lambda e1, 1/s (> 0).
        e0: initial error (e1, e2), (rad, rad/s).
        duration: horizon, s (> 0).
        u_max: actuator limit, N m (``inf``: none).
        sample_rate: controller rate for a sampled (zero-order hold) controller, Hz; None: continuous.
        box: the uncertainty box the step-size check and the design cover (default: ±20 % about ``plant``,
            which follows ``plant`` when it changes; a box given explicitly stays as given).
        reference: the desired trajectory x_d(t) (default: Eq. 29); its own bounds on v_d and a_d enter
            the design and the sets, and both engines track it.
        e_per: permissible |e1| of the design (Eq. 24), rad (> 0; the paper's pi/3600): Δδ = {|e1| < e_per,
            |s| <= lambda e_per} and Γ's boundary layer delta = lambda e_per follow from it.
        design_e0: the initial error (e1, e2) a case B or C design is made for (Appendix B), (rad, rad/s):
            Ω = {|s| < |s0|, |e1| <= max(|e1(0)|, |s0| / lambda)} with s0 from it, and h over Ω (the paper's
            (0.035, 0); an experiment file's [start] e0). Θ is built from :attr:`e0`, where the run starts.
        theta_e0: the initial error whose Θ (Eq. 11) the run is judged against, (rad, rad/s); None: :attr:`e0`.
            A replay that starts on Θ's face takes the Θ it tests from the original start.
        discretization: how a sampled controller discretises its law, "explicit" (u_k = law(s_k), the default)
            or "implicit" (backward Euler on the nominal plant, sgn and sat only, needs ``sample_rate``:
            :func:`smc_mujoco.servo.control.implicit_control`).
        law_inertia: the inertia J_n the implicit law predicts with, kg m^2 (> 0); None: the box's nominal J
            (:attr:`implicit_J`). A replay of one plant of a box gives it, so that its law is the study's.
        origin: how a command line names the design, e.g. ``"--config my.toml"`` for a scenario read from an
            experiment file ("": the paper scenario of :attr:`name`); the studies' replay commands start from
            it. Not compared.
    """

    name: str
    case: str
    law: str
    k: float
    gamma: float
    e0: tuple[float, float]
    plant: ServoParams = NOMINAL
    lam: float = 25.0
    duration: float = 5.0
    u_max: float = math.inf
    sample_rate: float | None = None
    box: UncertaintyBox | None = field(default=None)
    reference: Reference = field(default_factory=PaperReference)
    e_per: float = PAPER_DESIGNS["A"]["e_per"]
    design_e0: tuple[float, float] = (0.035, 0.0)
    theta_e0: tuple[float, float] | None = None
    discretization: str = "explicit"
    law_inertia: float | None = None
    origin: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        require_choice("law", self.law, LAWS)
        object.__setattr__(self, "k", require_positive("k", self.k))
        if self.law != "sgn":
            object.__setattr__(self, "gamma", require_positive("gamma", self.gamma))
        object.__setattr__(self, "lam", require_positive("lambda", self.lam))
        object.__setattr__(self, "duration", require_positive("duration", self.duration))
        e0 = (require_finite("e0[0]", self.e0[0]), require_finite("e0[1]", self.e0[1]))
        object.__setattr__(self, "e0", e0)
        if not math.isfinite(e0[1] + self.lam * e0[0]):
            raise UsageError(
                f"e0=({e0[0]!r}, {e0[1]!r}) gives s(0) = e2 + lambda e1 = {e0[1] + self.lam * e0[0]!r} "
                f"(lambda = {self.lam:g}); the initial error must keep s finite"
            )
        object.__setattr__(self, "e_per", require_positive("e_per", self.e_per))
        d0 = (require_finite("design_e0[0]", self.design_e0[0]), require_finite("design_e0[1]", self.design_e0[1]))
        object.__setattr__(self, "design_e0", d0)
        if self.case in ("B", "C") and d0[1] + self.lam * d0[0] == 0.0:
            raise UsageError(
                f"case {self.case} is designed for an initial error off the sliding surface: design_e0={d0!r} gives "
                "s(0) = e2 + lambda e1 = 0, an empty Omega (Eq. 34); give an e0 (or design_e0) with s(0) != 0"
            )
        if self.theta_e0 is not None:
            th = (require_finite("theta_e0[0]", self.theta_e0[0]), require_finite("theta_e0[1]", self.theta_e0[1]))
            object.__setattr__(self, "theta_e0", th)
        if not (self.u_max > 0):
            raise UsageError(f"u_max={self.u_max!r} must be > 0 (inf for no limit)")
        if self.sample_rate is not None:
            object.__setattr__(self, "sample_rate", require_positive("sample_rate", self.sample_rate))
        from smc_mujoco.servo.moves import PiecewiseReference

        _check_discretization(self.discretization, self.law, self.sample_rate)
        if self.law_inertia is not None:
            object.__setattr__(self, "law_inertia", require_positive("law_inertia", self.law_inertia))
        kinds = (PaperReference, SineReference, ProfileReference, ShiftedReference, PiecewiseReference)
        if not isinstance(self.reference, kinds):
            raise UsageError(
                f"reference={self.reference!r} is not a reference; allowed: PaperReference, SineReference, "
                "ProfileReference, ShiftedReference (smc_mujoco.servo.references), StepReference, MoveReference "
                "(smc_mujoco.servo.moves)"
            )
        if self.box is None or (self.box.follows_plant and self.box.nominal != self.plant):
            # the default box is built about the plant, and rebuilt when the plant changes (also under
            # dataclasses.replace, which passes the old box on); a box given explicitly is kept as it is
            object.__setattr__(self, "box", UncertaintyBox(nominal=self.plant, follows_plant=True))

    @property
    def implicit_period(self) -> float:
        """The period of an implicit sampled controller, s; 0.0 for an explicit or continuous one."""
        if self.discretization == "implicit" and self.sample_rate is not None:
            return 1.0 / self.sample_rate
        return 0.0

    @property
    def implicit_J(self) -> float:
        """The inertia J_n the implicit law predicts with, kg m^2: :attr:`law_inertia`, else the box's nominal J."""
        return self.law_inertia if self.law_inertia is not None else self.box.nominal.J

    @property
    def law_id(self) -> int:
        """Integer id of the law (see :mod:`smc_mujoco.servo.control`)."""
        return LAWS[self.law]

    @property
    def x0(self) -> tuple[float, float]:
        """Initial joint state (x, v) = e0 + (x_d(0), v_d(0)); Eq. 29 starts at rest at 0, so there it is e0."""
        if isinstance(self.reference, PaperReference):
            return self.e0
        xd, vd, _ = self.reference.evaluate(0.0)
        return self.e0[0] + float(xd), self.e0[1] + float(vd)

    @property
    def theta_start(self) -> tuple[float, float]:
        """The initial error Θ (Eq. 11) is built from: :attr:`theta_e0`, else :attr:`e0`."""
        return self.e0 if self.theta_e0 is None else self.theta_e0

    @property
    def reference_bounds(self) -> tuple[float, float]:
        """``(max |v_d|, max |a_d|)`` of the reference, the terms of h (Eq. A-1); Eq. 29's are 1 and 12 pi."""
        return self.reference.bounds()

    def replace(self, **changes: object) -> Scenario:
        """A copy with fields changed (validated again); a ``box`` passed here is kept even when the plant changes."""
        if "plant" in changes and "box" not in changes:
            changes["box"] = None
        elif isinstance(changes.get("box"), UncertaintyBox) and changes["box"].follows_plant:
            changes["box"] = dataclasses.replace(changes["box"], follows_plant=False)
        return dataclasses.replace(self, **changes)


def _check_discretization(discretization: str, law: str, sample_rate: float | None) -> None:
    """UsageError unless ``discretization`` is one of :data:`DISCRETIZATIONS` and an implicit one has a form."""
    require_choice("discretization", discretization, DISCRETIZATIONS)
    if discretization != "implicit":
        return
    if law not in IMPLICIT_LAWS:
        raise UsageError(
            f"discretization='implicit' has no form for law={law!r}; allowed: {', '.join(IMPLICIT_LAWS)} "
            "(or discretization='explicit')"
        )
    if sample_rate is None:
        raise UsageError(
            "discretization='implicit' needs a sampled controller; give sample_rate (Hz) or use 'explicit'"
        )


_EDGE = math.pi / 3600
_DELTA = math.pi / 144

#: The paper's seven scenarios, by name.
SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("A-origin", "A", "atan", 42.0, 141.0, (0.0, 0.0)),
        Scenario("A-edge-pos", "A", "atan", 42.0, 141.0, (_EDGE, 0.0)),
        Scenario("A-edge-neg", "A", "atan", 42.0, 141.0, (-_EDGE, 2 * _DELTA)),
        Scenario("B-1", "B", "sgn", 45.0, 0.0, (0.035, 0.0)),
        Scenario("B-2", "B", "sgn", 45.0, 0.0, (-0.035, 1.75)),
        Scenario("B-3", "B", "sgn", 45.0, 0.0, (0.0, -0.875)),
        Scenario("C-1", "C", "atan", 57.0, 141.0, (0.035, 0.0)),
    )
}


def get_scenario(name: str) -> Scenario:
    """The paper scenario called ``name`` (UsageError listing the valid names otherwise).

    Args:
        name: one of the keys of :data:`SCENARIOS` (A-origin, A-edge-pos, A-edge-neg, B-1, B-2, B-3, C-1).
    """
    require_choice("scenario", name, SCENARIOS)
    return SCENARIOS[name]


def shared_reference(scenarios: tuple[Scenario, ...]) -> Reference:
    """The one reference a batch of scenarios tracks (both engines step a batch against one table).

    Args:
        scenarios: (N,) the batch, N >= 1.

    Raises:
        UsageError: scenarios that track different references.
    """
    ref = scenarios[0].reference
    for sc in scenarios[1:]:
        if sc.reference != ref:
            raise UsageError(
                f"a batch mixes references ({sc.name!r} tracks another x_d than {scenarios[0].name!r}); "
                "simulate them separately"
            )
    return ref
