"""The certificate file of a proof and its independent checker.

A certificate (JSON) holds the design (law, k, gamma, lambda, u_max), the friction convention at v = 0,
the region (the plant box as outward-rounded float intervals, each set's exact rational bounds) and,
per s face, the certified boxes ``[e1_lo, e1_hi, t_lo, t_hi, bound]``: float endpoints (JSON writes a
float's shortest exact form) and the proven lower bound of the margin rounded down, N m.

:func:`check_certificate` trusts none of the prover's bookkeeping. For a file that names a paper
scenario it checks that the sets and the plant box are that scenario's at the stored gains. From the
sets' bounds alone it re-derives which faces must hold and their extents
(:func:`smc_mujoco.theory.regions.faces_of`) and checks that each face's boxes tile
``[e1 extent] x [0, 1]`` exactly: a guillotine partition, every node of the tiling cut through by a
line that no box crosses, down to boxes equal to their node, so a gap, an overlap, a shifted or a
dropped box fails. It re-evaluates every box with the enclosure of :mod:`smc_mujoco.theory.intervals`
and requires the stored bound to be > 0 and no larger than the recomputed one, re-proves the e1 faces
exactly, and re-checks a recorded counterexample. What it trusts is the enclosure (the arb
transcription of Eq. 27, 29, 30) and the exact set bounds.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from smc_mujoco.errors import UsageError, unreadable_value
from smc_mujoco.outputs.files import jsonable, write_text
from smc_mujoco.theory.certify import Certification
from smc_mujoco.theory.intervals import CONVENTIONS, PARAM_ORDER, Face, Law, Plants, box_bound, point_margin, upper
from smc_mujoco.theory.regions import ExactSet, exact_sets, faces_of, kinematic_proofs, plants_of

FORMAT = "smc-mujoco invariance certificate 1"


def certificate_dict(cert: Certification) -> dict[str, object]:
    """The certificate of a certification, as plain data."""
    sets = []
    for sp in cert.sets:
        faces = []
        for fp in sp.faces:
            f = fp.face
            faces.append({
                "name": f.name, "c": str(f.c), "side": f.side, "approach": f.approach, "e1": list(f.e1),
                "verdict": fp.verdict, "margin": fp.margin, "boxes": [list(b) for b in fp.boxes],
                "counterexample": None if fp.counterexample is None else vars(fp.counterexample),
            })  # fmt: skip
        sets.append({"set": sp.exact.as_dict(), "verdict": sp.verdict, "faces": faces})
    return {
        "format": FORMAT, "scenario": cert.scenario, "design": vars(cert.law), "convention": cert.convention,
        "convention_text": CONVENTIONS[cert.convention], "region": {"plants": cert.plants.bounds, "t": [0.0, 1.0]},
        "sets": sets,
    }  # fmt: skip


def write_certificate(path: str | Path, cert: Certification) -> Path:
    """Write the certificate atomically (through :func:`~smc_mujoco.outputs.files.write_text`)."""
    return write_text(path, json.dumps(jsonable(certificate_dict(cert)), allow_nan=False) + "\n")


@dataclass(frozen=True)
class CheckResult:
    """What the checker found.

    Attributes:
        ok: every claim of the file re-verified.
        problems: one line per failure.
        sets: ``{set name: verdict as re-verified}``.
        boxes: boxes re-evaluated.
    """

    ok: bool
    problems: list[str] = field(default_factory=list)
    sets: dict[str, str] = field(default_factory=dict)
    boxes: int = 0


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


def check_certificate(path: str | Path) -> CheckResult:
    """Re-verify a certificate file (see the module docstring)."""
    data = load_certificate(path)
    try:
        return _check(data)
    except (KeyError, TypeError, ValueError, IndexError, ZeroDivisionError, OverflowError) as exc:
        return CheckResult(False, [f"malformed certificate: {exc.__class__.__name__}: {exc}"])


def _region_problems(data: dict, plants: Plants) -> list[str]:
    """For a file that names a paper scenario: its sets and plant box must be that scenario's (at its gains)."""
    from smc_mujoco.sim.scenario import SCENARIOS

    name = data.get("scenario")
    if name not in SCENARIOS:
        return []
    d = data["design"]
    sc = SCENARIOS[name].replace(k=float(d["k"]), gamma=float(d["gamma"]))
    problems = []
    if [ExactSet.from_dict(e["set"]) for e in data["sets"]] != exact_sets(sc):
        problems.append(f"the sets are not scenario {name}'s (Eq. 11, 15, 17, 34 at its design)")
    if plants != plants_of(sc.box):
        problems.append(f"the plant box is not scenario {name}'s")
    return problems


def _check(data: dict) -> CheckResult:
    d = data["design"]
    law = Law(str(d["law"]), float(d["k"]), float(d["gamma"]), float(d["lam"]), float(d["u_max"] or math.inf))
    convention = str(data["convention"])
    if convention not in CONVENTIONS:
        return CheckResult(False, [f"convention {convention!r} is not known"])
    region = data["region"]["plants"]
    plants = Plants({n: (float(region[n][0]), float(region[n][1])) for n in PARAM_ORDER})
    if any(lo > hi for lo, hi in plants.bounds.values()):
        return CheckResult(False, ["a plant interval is empty"])
    problems: list[str] = _region_problems(data, plants)
    verdicts: dict[str, str] = {}
    n_boxes = 0
    for entry in data["sets"]:
        st = ExactSet.from_dict(entry["set"])
        if st.lam != Fraction(law.lam):
            problems.append(f"{st.name}: lambda {st.lam} differs from the design's {law.lam!r}")
        claimed = str(entry["verdict"])
        faces = {f["name"]: f for f in entry["faces"]}
        bad_before = len(problems)
        verdict = "proved"
        for face in faces_of(st):
            f = faces.get(face.name)
            if f is None:
                problems.append(f"{st.name}: face {face.name!r} is missing")
                continue
            stored = Face(face.name, Fraction(str(f["c"])), int(f["side"]), int(f["approach"]), tuple(f["e1"]))
            if stored != face:
                problems.append(f"{st.name}: face {face.name!r} is not the set's face ({stored} != {face})")
                continue
            if f["verdict"] == "falsified":
                ce = f["counterexample"]
                plant = {n: float(ce["plant"][n]) for n in PARAM_ORDER}
                m = point_margin(float(ce["e1"]), float(ce["t"]), plant, face, law)
                if not upper(m) < 0:
                    problems.append(f"{st.name} {face.name}: the counterexample does not check")
                verdict = "falsified"
                continue
            if f["verdict"] != "proved":
                verdict = "undecided" if verdict == "proved" else verdict
                continue
            gap = _tiles(f["boxes"], (face.e1[0], face.e1[1], 0.0, 1.0))
            if gap:
                problems.append(f"{st.name} {face.name}: {gap}")
            for b in f["boxes"]:
                n_boxes += 1
                got = box_bound((b[0], b[1]), (b[2], b[3]), face, law, plants, convention).bound
                if not (b[4] > 0 and b[4] <= got):
                    problems.append(f"{st.name} {face.name}: box {b[:4]} claims {b[4]!r} N m, re-evaluated {got!r}")
                    break
        for k in kinematic_proofs(st):
            if not k.proved:
                verdict = "falsified"
        if verdict != claimed:
            problems.append(f"{st.name}: claimed {claimed}, re-verified {verdict}")
        verdicts[st.name] = verdict if len(problems) == bad_before else "invalid"
    return CheckResult(not problems, problems, verdicts, n_boxes)
