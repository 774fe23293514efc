"""Diagnostic columns computed from the states, vectorised over output rows."""

from __future__ import annotations

import numpy as np

from ..physics.frames import direction_from, namespace, to_inertial, wrap_angle, yawed

__all__ = ["diagnostics"]


def diagnostics(model, states, wind, current) -> dict[str, np.ndarray]:
    """Speed over ground, leeway, apparent and true wind for states ``(n, n_states)``.

    - ``speed``: horizontal speed of G over ground (m/s);
    - ``leeway``: angle of the horizontal velocity through the water from the heading, positive to port (rad);
    - ``aws``, ``awa``: horizontal apparent wind (the opposite of the paper's apparent velocity) at G:
      speed (m/s) and the angle it comes from, from the heading, positive to port (rad);
    - ``tws``, ``twa``: true wind speed (m/s) and angle it comes from, from the bow (rad);
    - ``twd``: true wind direction, where it comes from, measured like psi (rad).
    ``wind`` and ``current`` are inertial ``(n, 3)`` or ``(3,)`` (m/s).  Any array namespace.
    """
    xp = namespace(states)
    kin = model.kinematics(states)
    ground = to_inertial(kin.R, kin.v)
    psi = states[:, model.state_names.index("psi")]
    wind = xp.broadcast_to(wind, ground.shape)
    through_water = yawed(psi, ground - xp.broadcast_to(current, ground.shape))
    apparent_wind = yawed(psi, wind - ground)
    twd = direction_from(wind)
    return {
        "speed": xp.hypot(ground[:, 0], ground[:, 1]),
        "leeway": xp.atan2(through_water[:, 1], through_water[:, 0]),
        "aws": xp.hypot(apparent_wind[:, 0], apparent_wind[:, 1]),
        "awa": xp.atan2(-apparent_wind[:, 1], -apparent_wind[:, 0]),
        "tws": xp.hypot(wind[:, 0], wind[:, 1]),
        "twa": wrap_angle(twd - psi),
        "twd": twd,
    }
