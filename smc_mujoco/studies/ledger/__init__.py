"""The claims ledger: the paper's ten claims checked in every engine and over the uncertainty box.

The data flows through six modules: :mod:`.runs` collects the simulations (:func:`.runs.collect_runs`),
with the two parameter sweeps in :mod:`.sweeps`; :mod:`.measures` measures trajectories;
:mod:`.claims` holds the ten evaluators ``Runs -> Claim`` and the ledger's tolerances, built on the
types of :mod:`.model`; :mod:`.report` turns the claims into report.json, report.md and the terminal
table. A new claim is an evaluator in :mod:`.claims` appended to its ``CLAIMS``.
"""
