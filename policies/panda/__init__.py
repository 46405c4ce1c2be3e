"""The paper's controllers for n joints on the Franka Panda (``docs/panda-controllers.md``):
ANNPFTIC, AFTIC and ``annpftic-robust`` (``PandaImpedancePolicy``, ``panda_controller_config``)
and the PRIVILEGED bound ``PandaOSCOracle``. Importing this package loads nothing heavy."""
