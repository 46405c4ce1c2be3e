"""The ``panda`` scenario group for ``forcetrack/PandaWall-v0`` (``--env forcetrack/PandaWall-v0
--suite panda``): every condition of the Panda's table task the controllers do not know.

The controllers assume the task's table (z = 0.30 m, K_e = 2000 N/m, B_e = 5 N·s/m), their
nominal arm and no payload or friction; each row changes the true plant through reset options
(``envs.panda.plant.PLANT_DEFAULTS``). Case 1 is F_d = 20 N, Case 2 20 + 8 sin 2t N. The gains
were tuned on other conditions (``docs/panda-controllers.md``), never on these."""

from __future__ import annotations

from forcetrack.train.scenarios import Scenario

_NOMINAL_HEIGHT = 0.30  # m: the task's table (envs.panda.task.SURFACE_HEIGHT)


def _row(name: str, description: str, **options: object) -> Scenario:
    return Scenario(f"panda_{name}", options=dict(options), description=description)


PANDA_SUITE: tuple[Scenario, ...] = (
    _row("nominal_case1", "the assumed table, Case 1", case=1),
    _row("nominal_case2", "the assumed table, Case 2", case=2),
    _row("stiffness_300", "K_e = 300 N/m (assumed 2000)", wall_stiffness=300.0),
    _row("stiffness_8000", "K_e = 8000 N/m", wall_stiffness=8000.0),
    _row("stiffness_30000", "K_e = 30 000 N/m", wall_stiffness=30_000.0),
    _row("low_2cm_case2", "the table 2 cm lower than assumed, Case 2", case=2,
         wall_position=_NOMINAL_HEIGHT - 0.02),
    _row("high_2cm", "the table 2 cm higher than assumed", wall_position=_NOMINAL_HEIGHT + 0.02),
    _row("noise_0.5N", "σ = 0.5 N sensor noise per component", force_noise_std=0.5),
    _row("payload_1kg", "an unknown 1 kg payload at the tool", payload_mass=1.0),
    _row("friction", "joint friction 0.5 N·m and surface friction μ = 0.2", joint_friction=0.5,
         wall_friction=0.2),
    _row("link_masses", "link masses and inertias +20 % (links 1–4) and −20 % (5–7)",
         link_mass_scale=(1.2, 1.2, 1.2, 1.2, 0.8, 0.8, 0.8)),
    _row("stiffness_step", "K_e from 2000 to 8000 N/m across y = 0 along the slide",
         wall_stiffness_profile=((-0.01, 2000.0), (0.01, 8000.0))),
    _row("moving_surface", "the table moving ±5 mm at 0.5 Hz along the normal",
         wall_motion=(0.005, 0.5, 0.0)),
)  # fmt: skip
