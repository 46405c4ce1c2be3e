"""The base of every outer loop's gains, in a module of its own.

Each outer loop's gains dataclass lives in that loop's module (``policies.outer_pid``,
``policies.outer_aftic``, ``policies.outer_admittance``) and subclasses ``OuterGains``; here, so
that ``policies.config`` (``ControllerConfig.outer``) and the loop modules import it without a
cycle.
"""

from __future__ import annotations


class OuterGains:
    """Base of every outer loop's gains: the type selects the loop (``policies.outer_loop``)."""
