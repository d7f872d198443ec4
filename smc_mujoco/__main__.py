"""``python -m smc_mujoco`` is the ``smc-mujoco`` command."""

from smc_mujoco.cli import console_main

console_main()
