"""The certificate file of a proof and its independent checker.

A certificate (JSON) holds the design (law, k, gamma, lambda, u_max), the friction convention at v = 0,
the reference (kind and parameters, or a profile's file and its SHA-256) and the phases proved, the
region (the plant box as outward-rounded float intervals, each set's exact rational bounds), the hold
period of a sampled controller, and, per s face, the certified boxes ``[e1_lo, e1_hi, t_lo, t_hi, bound]``:
float endpoints (JSON writes a float's shortest exact form) and the proven lower bound of the margin
rounded down, N m. A binding digest (SHA-256 of the rest) shows whether the file was edited after it
was written: it is no signature, every claim is re-verified whatever it says.

:func:`check_certificate` trusts none of the prover's bookkeeping. It takes the law from the closed list
(sgn, atan, sat, tanh) with admissible gains, rebuilds the reference from its record (a profile's file must
still have the recorded SHA-256), and, for a file made from a paper scenario, checks that the sets, the
plant box and the reference are that scenario's; given ``design`` (a scenario of one's own) it checks that
the law, gains, box, reference, sets and hold period are that design's. From the sets' bounds alone it
re-derives which faces must hold and their extents (:func:`smc_mujoco.theory.regions.faces_of`) and checks
that each face's boxes tile ``[e1 extent] x [phases]`` exactly: a guillotine partition, every node of the
tiling cut through by a line that no box crosses, down to boxes equal to their node, so a gap, an
overlap, a shifted or a dropped box fails. It re-evaluates every box with the enclosure of
:mod:`smc_mujoco.theory.intervals` and requires the stored bound to be > 0 and no larger than the
recomputed one, a face's and a set's stated margin to be their boxes' smallest bound, re-proves the e1
faces exactly, re-checks a recorded counterexample, and re-runs the band proof of a sampled controller.
What it trusts is the enclosure (the arb transcription of Eq. 27, 30 and the reference) and the exact set
bounds.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from smc_mujoco.errors import UsageError, unreadable_value
from smc_mujoco.files import jsonable, write_text
from smc_mujoco.servo.names import LAWS
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.certify import Certification
from smc_mujoco.theory.enclosures import RefEnclosure, enclosure_from_record, enclosure_of
from smc_mujoco.theory.intervals import CONVENTIONS, PARAM_ORDER, Face, Law, Plants, box_bound, point_margin, upper
from smc_mujoco.theory.regions import ExactSet, exact_sets, faces_of, kinematic_proofs, plants_of

FORMAT = "smc-mujoco invariance certificate 1"


def _binding(data: dict) -> str:
    """The SHA-256 of the certificate's content (everything but the binding itself), canonical JSON."""
    body = {k: v for k, v in data.items() if k != "binding"}
    text = json.dumps(jsonable(body), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def certificate_dict(cert: Certification, *, folder: Path | None = None, source: dict | None = None) -> dict:
    """The certificate of a certification, as plain data, its binding digest included.

    Args:
        cert: the proofs.
        folder: where the certificate will lie: a profile reference's file is recorded relative to it.
        source: where the design came from, ``{"scenario": NAME}`` or ``{"config": FILE}`` (default: the scenario).
    """
    sets = []
    for sp in cert.sets:
        faces = []
        for fp in sp.faces:
            f = fp.face
            faces.append({
                "name": f.name, "c": str(f.c), "side": f.side, "approach": f.approach, "e1": list(f.e1),
                "t": list(f.t), "verdict": fp.verdict, "margin": fp.margin, "boxes": [list(b) for b in fp.boxes],
                "counterexample": None if fp.counterexample is None else vars(fp.counterexample),
            })  # fmt: skip
        sets.append({"set": sp.exact.as_dict(), "verdict": sp.verdict, "margin": sp.margin, "covers": sp.covers,
                     "reason": sp.reason, "faces": faces})  # fmt: skip
    reference = cert.ref.record()
    if reference.get("file") and folder is not None:
        reference["file"] = os.path.relpath(Path(str(reference["file"])).resolve(), Path(folder).resolve())
    data = {
        "format": FORMAT, "scenario": cert.scenario, "source": source or {"scenario": cert.scenario},
        "design": vars(cert.law), "convention": cert.convention, "convention_text": CONVENTIONS[cert.convention],
        "region": {"plants": cert.plants.bounds, "t": list(cert.ref.domain)}, "reference": reference,
        "sample_period": cert.sample_period, "sets": sets,
    }  # fmt: skip
    if cert.implicit_nominal_J is not None:  # the implicit law's proof: its law and the inertia it predicts with
        data["discretization"], data["implicit_nominal_J"] = "implicit", cert.implicit_nominal_J
    data = jsonable(data)
    data["binding"] = _binding(data)
    return data


def write_certificate(path: str | Path, cert: Certification, *, source: dict | None = None) -> Path:
    """Write the certificate atomically (through :func:`~smc_mujoco.files.write_text`)."""
    data = certificate_dict(cert, folder=Path(path).parent, source=source)
    return write_text(path, json.dumps(data, allow_nan=False) + "\n")


@dataclass(frozen=True)
class CheckResult:
    """What the checker found.

    Attributes:
        ok: every claim of the file re-verified.
        problems: one line per failure.
        sets: ``{set name: verdict as re-verified}``.
        boxes: boxes re-evaluated.
        design: what the certificate binds (law, k, gamma, lambda, u_max, friction convention, plant box,
            reference, hold period), as read from it, for the checker to print.
    """

    ok: bool
    problems: list[str] = field(default_factory=list)
    sets: dict[str, str] = field(default_factory=dict)
    boxes: int = 0
    design: dict[str, object] = field(default_factory=dict)


def _tiles(boxes: list[list[float]], region: tuple[float, float, float, float]) -> str | None:
    """None when the boxes tile the region exactly (guillotine partition), else what is wrong."""
    stack = [(region, boxes)]
    while stack:
        r, bs = stack.pop()
        if not bs:
            return f"nothing covers e1 in [{r[0]!r}, {r[1]!r}], t in [{r[2]!r}, {r[3]!r}]"
        if len(bs) == 1:
            if tuple(bs[0][:4]) != r:
                return f"box {bs[0][:4]} does not fill e1 in [{r[0]!r}, {r[1]!r}], t in [{r[2]!r}, {r[3]!r}]"
            continue
        cut = None
        for dim in (0, 1):
            lo, hi = 2 * dim, 2 * dim + 1
            order = sorted(bs, key=lambda b: b[lo])
            if order[0][lo] > r[lo]:
                return f"a gap at the lower edge {r[lo]!r} of coordinate {('e1', 't')[dim]}"
            reach = -math.inf
            for i in range(len(order) - 1):
                reach = max(reach, order[i][hi])
                if reach < order[i + 1][lo]:
                    return f"a gap in {('e1', 't')[dim]} between {reach!r} and {order[i + 1][lo]!r}"
                if reach == order[i + 1][lo]:
                    cut = (dim, reach, order[: i + 1], order[i + 1 :])
                    break
            if cut:
                break
        if cut is None:
            return f"boxes overlap or do not tile e1 in [{r[0]!r}, {r[1]!r}], t in [{r[2]!r}, {r[3]!r}]"
        dim, c, left, right = cut
        rl, rr = list(r), list(r)
        rl[2 * dim + 1], rr[2 * dim] = c, c
        stack += [(tuple(rl), left), (tuple(rr), right)]
    return None


def load_certificate(path: str | Path) -> dict:
    """The file's data; UsageError for a file that is missing, unreadable or not a certificate."""
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"FILE={str(path)!r} does not exist or is not a file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        what = exc.__class__.__name__
        raise UsageError(f"FILE={str(path)!r} is not a certificate (not readable JSON: {what})") from None
    except (RecursionError, ValueError) as exc:  # nested past the recursion limit, a 4301-digit integer
        why = unreadable_value(exc)
        raise UsageError(f"FILE={str(path)!r} is not a certificate (not readable JSON: {why})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UsageError(f"FILE={str(path)!r} is not a certificate (no format {FORMAT!r})")
    return data


def check_certificate(path: str | Path, *, design: Scenario | None = None) -> CheckResult:
    """Re-verify a certificate file (see the module docstring).

    Args:
        path: the certificate.
        design: the scenario the certificate must be for (its law, gains, box, reference, sets, hold period);
            None: only the file's own consistency and its proofs are checked.
    """
    data = load_certificate(path)
    try:
        return _check(data, base=Path(path).parent, design=design)
    except (KeyError, TypeError, ValueError, IndexError, ZeroDivisionError, AttributeError, OverflowError) as exc:
        return CheckResult(False, [f"malformed certificate: {exc.__class__.__name__}: {exc}"])


def _region_problems(data: dict, plants: Plants, ref: RefEnclosure) -> list[str]:
    """For a file made from a paper scenario: its sets, plant box and reference must be that scenario's."""
    from smc_mujoco.servo.scenario import SCENARIOS

    name = (data.get("source") or {}).get("scenario", data.get("scenario"))
    if name not in SCENARIOS or "config" in (data.get("source") or {}):
        return []
    d = data["design"]
    sc = SCENARIOS[name].replace(k=float(d["k"]), gamma=float(d["gamma"]))
    problems = []
    if [ExactSet.from_dict(e["set"]) for e in data["sets"]] != exact_sets(sc):
        problems.append(f"the sets are not scenario {name}'s (Eq. 11, 15, 17, 34 at its design)")
    if plants != plants_of(sc.box):
        problems.append(f"the plant box is not scenario {name}'s")
    if ref.kind != "paper":
        problems.append(f"the reference is not scenario {name}'s (Eq. 29)")
    return problems


def _law(d: dict) -> tuple[Law | None, list[str]]:
    """The design as the checker takes it: a law of the closed list with admissible gains, or the problems."""
    name = d.get("law")
    problems = []
    if name not in LAWS:
        problems.append(f"law {name!r} is not one the prover knows; allowed: {', '.join(LAWS)}")
    nums = {}
    for key in ("k", "gamma", "lam", "u_max"):
        v = d.get(key)
        if key == "u_max" and v is None:
            v = math.inf  # JSON has no inf: the writer's null
        if isinstance(v, bool) or not isinstance(v, (int, float)) or abs(v) > 1e300 and key != "u_max":
            shown = f"an integer of {len(str(abs(v)))} digits" if isinstance(v, int) else repr(v)[:40]
            problems.append(f"{key}={shown} is not a number the prover takes (a finite float)")
            continue
        nums[key] = float(v)
    for key in ("k", "lam", "u_max"):
        if key in nums and not nums[key] > 0:
            problems.append(f"{key}={nums[key]!r} must be > 0")
    if name != "sgn" and "gamma" in nums and not nums["gamma"] > 0:
        problems.append(f"gamma={nums['gamma']!r} must be > 0 for the {name} law")
    if problems:
        return None, problems
    return Law(str(name), nums["k"], nums["gamma"], nums["lam"], nums["u_max"]), []


def _design_problems(data: dict, law: Law, plants: Plants, ref: RefEnclosure, design: Scenario) -> list[str]:
    """The certificate must be the given scenario's: law and gains, box, reference, sets and hold period."""
    from smc_mujoco.theory.certify import law_of

    problems = []
    want = law_of(design)
    if want != law:
        problems.append(f"the design is not {design.name}'s: the file has {vars(law)}, the design {vars(want)}")
    if plants != plants_of(design.box):
        problems.append(f"the plant box is not {design.name}'s")
    mine = enclosure_of(design.reference).record()
    theirs = data.get("reference") or {}
    keys = ("kind", "amplitude", "frequency", "offset", "phase", "sha256")
    if any(mine.get(k) != theirs.get(k) for k in keys):
        problems.append(f"the reference is not {design.name}'s ({mine['kind']})")
    if [ExactSet.from_dict(e["set"]) for e in data["sets"]] != exact_sets(design):
        problems.append(f"the sets are not {design.name}'s")
    period = None if design.sample_rate is None else 1.0 / design.sample_rate
    if data.get("sample_period") != period:
        problems.append(f"the hold period {data.get('sample_period')!r} s is not {design.name}'s ({period!r})")
    if data.get("discretization", "explicit") != design.discretization:
        problems.append(f"the proofs are for the {data.get('discretization', 'explicit')} law; {design.name}'s "
                        f"sampled law is {design.discretization}")  # fmt: skip
    elif design.discretization == "implicit" and data.get("implicit_nominal_J") != design.implicit_J:
        problems.append(f"the implicit law's nominal J {data.get('implicit_nominal_J')!r} is not {design.name}'s")
    return problems


def _check(data: dict, *, base: Path, design: Scenario | None) -> CheckResult:
    problems: list[str] = []
    if data.get("binding") != _binding(data):
        problems.append("the content differs from what was written (binding digest): it was edited after the proof")
    law, bad = _law(data["design"])
    convention = str(data["convention"])
    if convention not in CONVENTIONS:
        bad.append(f"convention {convention!r} is not known; allowed: {', '.join(CONVENTIONS)}")
    try:
        ref = enclosure_from_record(data.get("reference") or {"kind": "paper"}, base=base)
    except UsageError as exc:
        bad.append(str(exc))
        ref = None
    if bad or law is None or ref is None:
        return CheckResult(False, problems + bad)
    region = data["region"]["plants"]
    plants = Plants({n: (float(region[n][0]), float(region[n][1])) for n in PARAM_ORDER})
    if any(lo > hi for lo, hi in plants.bounds.values()):
        return CheckResult(False, [*problems, "a plant interval is empty"])
    shown = {**vars(law), "convention": convention, "plants": plants.bounds, "reference": ref.describe(),
             "sample_period": data.get("sample_period")}  # fmt: skip
    problems += _region_problems(data, plants, ref)
    if design is not None:
        problems += _design_problems(data, law, plants, ref, design)
    verdicts: dict[str, str] = {}
    n_boxes = 0
    for entry in data["sets"]:
        st = ExactSet.from_dict(entry["set"])
        bad_before = len(problems)
        hold = (data.get("sample_period"), data.get("implicit_nominal_J"))
        verdict, n = _check_set(entry, st, law, plants, ref, convention, hold, problems)
        n_boxes += n
        if verdict != str(entry["verdict"]):
            problems.append(f"{st.name}: claimed {entry['verdict']}, re-verified {verdict}")
        verdicts[st.name] = verdict if len(problems) == bad_before else "invalid"
    return CheckResult(not problems, problems, verdicts, n_boxes, shown)


def _check_proved_face(f: dict, st: ExactSet, face: Face, law: Law, plants: Plants, convention: str,
                       problems: list[str]) -> tuple[int, list]:  # fmt: skip
    """Re-verify a face claimed proved: its boxes tile it, its margin is theirs, and each box's bound holds
    again (up to the first that does not); returns (boxes evaluated, the boxes' bounds)."""
    gap = _tiles(f["boxes"], (face.e1[0], face.e1[1], face.t[0], face.t[1]))
    if gap:
        problems.append(f"{st.name} {face.name}: {gap}")
    bounds = [b[4] for b in f["boxes"]]
    if bounds and f.get("margin") != min(bounds):
        problems.append(f"{st.name} {face.name}: the stated margin {f.get('margin')!r} N m is not its boxes' "
                        f"smallest bound {min(bounds)!r}")  # fmt: skip
    n_boxes = 0
    for b in f["boxes"]:
        n_boxes += 1
        got = box_bound((b[0], b[1]), (b[2], b[3]), face, law, plants, convention).bound
        if not (b[4] > 0 and b[4] <= got):
            problems.append(f"{st.name} {face.name}: box {b[:4]} claims {b[4]!r} N m, re-evaluated {got!r}")
            break
    return n_boxes, bounds


def _check_set(entry: dict, st: ExactSet, law: Law, plants: Plants, ref: RefEnclosure, convention: str,
               hold: tuple[float | None, float | None], problems: list[str]) -> tuple[str, int]:  # fmt: skip
    """Re-verify one set's entry; appends what is wrong to ``problems``; returns (verdict, boxes evaluated).

    ``hold``: the certificate's sample period, s, and the implicit law's nominal J, kg m^2 (each None when absent).
    """
    period, implicit_J = hold
    if st.lam != Fraction(law.lam):
        problems.append(f"{st.name}: lambda {st.lam} differs from the design's {law.lam!r}")
    if entry["verdict"] == "not covered":
        return "not covered", 0
    if period is not None and implicit_J is not None:
        from smc_mujoco.theory.sampled import prove_held_implicit

        return prove_held_implicit(st, law, plants, ref, float(period), float(implicit_J), budget=4000).verdict, 0
    if period is not None:
        from smc_mujoco.theory.sampled import prove_held

        got = prove_held(st, law, plants, ref, float(period), budget=4000)
        return got.verdict, 0
    faces = {f["name"]: f for f in entry["faces"]}
    verdict, n_boxes, margins = "proved", 0, []
    for face in faces_of(st, ref):
        f = faces.get(face.name)
        if f is None:
            problems.append(f"{st.name}: face {face.name!r} is missing")
            continue
        stored = Face(face.name, Fraction(str(f["c"])), int(f["side"]), int(f["approach"]), tuple(f["e1"]),
                      t=tuple(f.get("t", (0.0, 1.0))), ref=ref)  # fmt: skip
        if stored != face:
            problems.append(f"{st.name}: face {face.name!r} is not the set's face ({stored} != {face})")
            continue
        if f["verdict"] == "falsified":
            ce = f["counterexample"]
            plant = {n: float(ce["plant"][n]) for n in PARAM_ORDER}
            if not upper(point_margin(float(ce["e1"]), float(ce["t"]), plant, face, law)) < 0:
                problems.append(f"{st.name} {face.name}: the counterexample does not check")
            verdict = "falsified"
            continue
        if f["verdict"] != "proved":
            verdict = "undecided" if verdict == "proved" else verdict
            continue
        n, bounds = _check_proved_face(f, st, face, law, plants, convention, problems)
        n_boxes += n
        margins += bounds
    for k in kinematic_proofs(st):
        if not k.proved:
            verdict = "falsified"
    if verdict == "proved" and "margin" in entry and margins and entry["margin"] != min(margins):
        problems.append(f"{st.name}: the stated margin {entry['margin']!r} N m is not its faces' {min(margins)!r}")
    return verdict, n_boxes
