"""The ledger's box search: it measures what the sampling measured, finds what the sampling missed, and says so."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.studies.ledger import claims as ledger_claims
from smc_mujoco.studies.ledger import report as ledger_report
from smc_mujoco.studies.ledger.search import (
    BoxSearch,
    groups_read,
    plant_margins,
    search_batch,
    search_boxes,
    search_claim,
    with_search,
)

SCHEMA = json.loads((Path(__file__).resolve().parents[1] / "docs" / "report-schema.json").read_text())


def _evaluator(claim_id: int):
    return next(ev for ev in ledger_claims.CLAIMS if ev.__name__.startswith(f"claim{claim_id}_"))


def test_groups_read_names_the_batches_and_scenarios_each_claim_reads(quick_runs):
    assert groups_read(_evaluator(2), quick_runs) == {"A": ("A-origin", "A-edge-pos", "A-edge-neg")}
    assert groups_read(_evaluator(3), quick_runs) == {"A": ("A-origin",)}
    assert groups_read(_evaluator(9), quick_runs) == {"C": ("C-1",)}
    assert groups_read(_evaluator(8), quick_runs) == {"C": ("C-1",), "B": ("B-1",)}  # C-1's TV(u) against B-1's


@pytest.mark.parametrize("claim_id", [2, 3, 8, 9])
def test_search_reruns_the_sampled_worst_plant_bit_for_bit(quick_runs, claim_id):
    """The search's first plant is the sampled worst one: its margin is the sampled worst margin exactly."""
    ev = _evaluator(claim_id)
    sampled = ev(quick_runs).box
    found = search_claim(ev, quick_runs, budget=10, seed=0)
    assert found.start_margin == sampled.worst_margin
    assert found.evaluations == 10 and found.generations == 2  # the rerun, then one generation of 9
    # the reported worst plant, run again, gives the reported margin; the rerun is it only if nothing was lower
    plant = UncertaintyBox().nominal.replace(**found.worst_plant)
    again, _ = plant_margins(ev, quick_runs, groups_read(ev, quick_runs), [plant])
    assert again[0] == found.worst_margin
    assert (found.worst_evaluation == 0) == (found.worst_margin == found.start_margin)


def _interior_runs(runs, plants):
    """``runs`` with the box sampled at ``plants`` only (no vertices): a sampling that misses the corners."""
    batches = {g: search_batch(b, plants) for g, b in runs.box.items()}
    return dataclasses.replace(runs, box=batches, box_plants=list(plants), n_vertices=0)


def test_search_finds_the_worse_plant_a_poor_sampling_misses(quick_runs):
    """Claim 3's max|e1| grows towards the box's corners: sampled only near the nominal plant, the
    sampling's worst is mild; the search, started there, finds a worse plant and the ledger says so."""
    box = UncertaintyBox()
    near = [box.nominal.replace(**{k: getattr(box.nominal, k) * f for k in box.names}) for f in (0.98, 1.0, 1.02)]
    runs = _interior_runs(quick_runs, near)
    ev = _evaluator(3)
    claim = ev(runs)
    found = search_claim(ev, runs, budget=37, seed=0, claim=claim)
    assert found.worst_margin < claim.box.worst_margin
    # the reported plant, run again, gives the reported margin
    plant = box.nominal.replace(**found.worst_plant)
    again, _ = plant_margins(ev, runs, groups_read(ev, runs), [plant])
    assert again[0] == found.worst_margin
    merged = with_search(claim, found, "unused").box
    assert merged.found_by == "search" and merged.worst_kind == "search"
    assert merged.worst_margin == found.worst_margin and merged.worst_plant == found.worst_plant
    assert merged.fraction_holds == claim.box.fraction_holds  # over the sampled runs, as before


def _fake_search(margin: float, verdict: str) -> BoxSearch:
    return BoxSearch(budget=10, evaluations=10, generations=2, start_margin=0.5, worst_margin=margin, worst_value=1.0,
                     worst_scenario="A-origin", worst_plant={"J": 0.2}, worst_evaluation=4, verdict=verdict, seed=0,
                     wall_s=0.1)  # fmt: skip


def test_a_searched_counterexample_turns_a_holding_box_into_a_failing_one(quick_runs):
    claim = _evaluator(2)(quick_runs)
    assert claim.box.verdict == "holds"
    failed = with_search(claim, _fake_search(-0.25, "fails"), "unused")
    assert failed.box.verdict == "fails" and failed.verdict == "fails" and failed.box.worst_margin == -0.25
    kept = with_search(claim, _fake_search(claim.box.worst_margin + 0.1, "holds"), "unused")
    assert kept.box.found_by == "sampling" and kept.box.worst_kind == claim.box.worst_kind
    assert kept.box.worst_margin == claim.box.worst_margin and kept.box.verdict == "holds"


def test_the_report_says_where_the_worst_plant_came_from(quick_runs):
    searched = dataclasses.replace(quick_runs, box_search=search_boxes(quick_runs, budget=10, seed=0))
    rep = ledger_report.ledger(searched)
    jsonschema.Draft202012Validator(SCHEMA).validate(rep)
    boxed = [c for c in rep["claims"] if c["box"]]
    assert len(boxed) == 8
    for c in boxed:
        s = c["box"]["search"]
        assert s["evaluations"] == 10 and c["box"]["found_by"] in ("sampling", "search")
        assert (c["box"]["found_by"] == "search") == (s["worst_margin"] < s["start_margin"])
    md = ledger_report.format_markdown(rep)
    assert md.count("The CMA-ES search (10 plants, from the sampled worst plant)") == 8
    table = ledger_report.format_table(rep)
    assert max(len(line) for line in table.splitlines()) <= ledger_report.TABLE_WIDTH
    found = [c["id"] for c in boxed if c["box"]["found_by"] == "search"]
    summary = ledger_report.search_summary(rep)
    assert summary in " ".join(table.split())
    assert summary.startswith("Box search (CMA-ES, up to 10 plants a claim from the sampled worst): ")
    if found:
        assert ", ".join(map(str, found)) in summary
    else:
        assert "none worse than the sampling's worst plant" in summary and "for any of the 8 claims" in summary

    plain = ledger_report.ledger(quick_runs)  # no search requested
    jsonschema.Draft202012Validator(SCHEMA).validate(plain)
    for c in plain["claims"]:
        if c["box"]:
            assert c["box"]["search"] == {"why": "no box search was requested"}
            assert ledger_report.worst_from(c["box"]).endswith("(no search)")
    assert "Not searched (no box search was requested)" in ledger_report.format_markdown(plain)
    assert "Box: sampled only, not searched (no box search was requested)." in " ".join(
        ledger_report.format_table(plain).split()
    )


def test_the_search_is_reproducible(quick_runs):
    ev = _evaluator(4)
    a = search_claim(ev, quick_runs, budget=19, seed=3)
    b = search_claim(ev, quick_runs, budget=19, seed=3)
    assert dataclasses.replace(a, wall_s=0) == dataclasses.replace(b, wall_s=0)
    assert np.isfinite(a.worst_margin)


def test_check_searches_the_box_of_your_design(tmp_path, capsys):
    """``check`` runs the same search over the design's own box, and says when it did not."""
    from smc_mujoco.cli import main

    toml = tmp_path / "design.toml"
    assert main(["init", str(toml)]) == 0
    base = ["check", str(toml), "--no-mujoco", "--n", "0", "--duration", "1.5"]
    assert main([*base, "--out", str(tmp_path / "on"), "--search-plants", "10"]) == 0
    table = capsys.readouterr().out
    assert "worst from" in table
    rep = json.loads((tmp_path / "on" / "report.json").read_text())
    boxed = [c for c in rep["claims"] if c["box"]]
    assert boxed and all(c["box"]["search"]["evaluations"] == 10 for c in boxed)
    assert all(c["box"]["search"]["start_margin"] == c["box"]["worst_margin"] or c["box"]["found_by"] == "search"
               for c in boxed)  # fmt: skip
    assert "The CMA-ES search (10 plants" in (tmp_path / "on" / "report.md").read_text()
    assert main([*base, "--out", str(tmp_path / "off"), "--search-plants", "0"]) == 0
    off = json.loads((tmp_path / "off" / "report.json").read_text())
    assert all(c["box"]["search"] == {"why": "the box search was turned off (--search-plants 0)"}
               for c in off["claims"] if c["box"])  # fmt: skip
