"""Diagnostic columns computed from the states, vectorised over output rows."""

from __future__ import annotations

import numpy as np

from ..physics.frames import (
    direction_from,
    horizontal_norm,
    namespace,
    to_inertial,
    vector,
    wrap_angle,
    yawed,
)

__all__ = ["DIAGNOSTICS", "diagnostics"]

#: The diagnostic columns, in file order.
DIAGNOSTICS = ("speed", "leeway", "aws", "awa", "tws", "twa", "twd")


def diagnostics(model, states, wind, current, names=DIAGNOSTICS) -> dict[str, np.ndarray]:
    """Speed over ground, leeway, apparent and true wind for states ``(n, n_states)``: the columns ``names``
    (of :data:`DIAGNOSTICS`), each ``(n,)``.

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
    zero = xp.zeros_like(psi)
    wind = vector(wind)
    columns = {}
    for name in names:
        if name == "speed":
            columns[name] = horizontal_norm(ground)
        elif name == "leeway":
            forward, port = yawed(psi, ground - vector(current))
            columns[name] = xp.atan2(port, forward)
        elif name in ("aws", "awa"):
            forward, port = yawed(psi, wind - ground)
            columns[name] = (xp.sqrt(forward * forward + port * port) if name == "aws"
                             else xp.atan2(-port, -forward))
        elif name == "tws":
            columns[name] = zero + horizontal_norm(wind)
        else:
            twd = zero + direction_from(wind)
            columns[name] = wrap_angle(twd - psi) if name == "twa" else twd
    return columns
