"""Free-space ↔ contact mode logic (errata D2, D3; the paper gives none beyond eq. 31).

Three modes along the wall normal x (y always tracks y_d; the wall is frictionless):

- ``FREE``: X_c,x = x_d.
- ``CONTACT``: X_c,x from the outer loop (PID impedance or AFTIC). Entered when the filtered
  measured force reaches the engage threshold while the path is at, near (``engage_margin``) or
  beyond the assumed wall, so a wall met early or late is handled the same way.
- ``RELEASE``: the path has come back out; X_c,x = x_d + Δ(t) where Δ decays from the contact
  command's offset (position, velocity, acceleration) to zero with a minimum-jerk quintic: the
  transfer is bumpless and y is untouched. Then ``FREE``.

Re-engagement is *armed* only once the path has been clear of the wall band, so the force that
remains for a few milliseconds after release cannot re-trigger contact.
"""

from __future__ import annotations

from numba import njit

FREE = 0.0
CONTACT = 1.0
RELEASE = 2.0


@njit(cache=True, error_model="numpy", inline="always")
def path_clear_of_wall(x_des: float, wall: float, engage_margin: float) -> bool:
    """The path is out of the engage band: contact may be re-armed."""
    return x_des < wall - engage_margin


@njit(cache=True, error_model="numpy", inline="always")
def should_engage(
    armed: bool,
    detected_force: float,
    x_des: float,
    wall: float,
    engage_force: float,
    margin: float,
) -> bool:
    """Contact detected while the path is at or into the (assumed) wall, or within the margin."""
    return armed and detected_force >= engage_force and x_des >= wall - margin


@njit(cache=True, error_model="numpy", inline="always")
def should_release(x_des: float, dx_des: float, wall: float, release_margin: float) -> bool:
    """The path has come back out of the (assumed) wall and is moving away from it."""
    return x_des < wall - release_margin and dx_des < 0.0
