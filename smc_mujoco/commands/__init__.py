"""One module per command of the ``smc-mujoco`` command line, each with ``add(subparsers)`` and ``run(args)``.

A new command is a new module here and its name in :data:`COMMANDS` (the order of ``--help``).
"""

COMMANDS: tuple[str, ...] = (
    "simulate", "design", "view", "compare", "paper", "check", "montecarlo", "falsify", "invariance", "certify",
    "robustness", "identify", "init",
)  # fmt: skip
