"""Open loop: sail and rudder angles held constant (``[control] mode = "open_loop"``)."""

from __future__ import annotations

import numpy as np

__all__ = ["OpenLoopController"]


class OpenLoopController:
    """Constant commands; no state, no samples.

    The controller protocol that :func:`sailsim.sim.simulate` drives:

    - ``state_names``: continuous controller states integrated with the plant;
    - ``initial(plant_state) -> (state, memory)``: continuous state ``(n,)`` and discrete memory;
    - ``sample_times(t_final)``: instants of discrete updates (the integrator stops at each);
    - ``breakpoints(t_final)``: other instants where the commands jump (reference steps);
    - ``update(t, plant_state, state, memory) -> (state, memory)`` at each sample instant;
    - ``commands(t, plant_state, state, memory) -> (delta_s, delta_r)`` (rad, before saturation);
    - ``derivative(t, plant_state, state, memory) -> state_dot``;
    - ``outputs(t, plant_state, state, memory) -> dict`` of extra trajectory columns.
    """

    state_names: tuple[str, ...] = ()

    def __init__(self, delta_s: float, delta_r: float):
        self.delta_s, self.delta_r = float(delta_s), float(delta_r)

    def initial(self, plant_state):
        return np.zeros(0), None

    def sample_times(self, t_final: float):
        return np.zeros(0)

    def breakpoints(self, t_final: float):
        return np.zeros(0)

    def update(self, t, plant_state, state, memory):
        return state, memory

    def commands(self, t, plant_state, state, memory):
        return self.delta_s, self.delta_r

    def derivative(self, t, plant_state, state, memory):
        return np.zeros(0)

    def outputs(self, t, plant_state, state, memory):
        return {}
