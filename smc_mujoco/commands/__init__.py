"""One module per command of the ``smc-mujoco`` command line, each with ``add(subparsers)`` and ``run(args)``.

A new command is a new module here and its name in :data:`COMMANDS` (the order of ``--help``); a name with a
hyphen is the module's name with an underscore (``export-c``: ``export_c.py``).
"""

COMMANDS: tuple[str, ...] = (
    "simulate", "design", "view", "compare", "paper", "check", "montecarlo", "falsify", "invariance", "certify",
    "robustness", "identify", "init", "export-c",
)  # fmt: skip
