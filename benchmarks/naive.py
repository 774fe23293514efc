"""A naive, hand-vectorised NumPy loop of the 3-DOF closed loop: the reference the batched engine is timed
against (``benchmarks/speed.py``).

The same physics and step as :func:`sailsim.sim.simulate_batch` runs for the Fig. 4 case with the heading
controller sampled at every step: the 3-DOF model (17)-(18) with the exact foil force of (1) and (11)
(``F = -lam c0 |v_a| v_a - 2 lam c1 |v_a| (v_a . n) n``) for sail, rudder and keel, hull resistance and yaw
damping of 3.1.4, no current; the backstepping law (19)-(22) with its ``asin`` rudder allocation and the
optimal sail rule of section 4.2, ``c_hat`` integrated by forward Euler over each period; RK4.  Written
out component by component for ``(N,)`` arrays, the way one would code it by hand, with none of the
generic kernels: :func:`check` shows that it gives the engine's numbers.
"""

from __future__ import annotations

import numpy as np


def _foil(lam, c0, c1, vx, vy, nx, ny):
    """Body x, y force of a foil whose apparent velocity ``(vx, vy, 0)`` and normal ``(nx, ny, 0)``."""
    speed = np.hypot(vx, vy)
    across = vx * nx + vy * ny
    return (-lam * c0 * speed * vx - 2.0 * lam * c1 * speed * across * nx,
            -lam * c0 * speed * vy - 2.0 * lam * c1 * speed * across * ny)


def rhs(state, delta_s, delta_r, boat, env, wind):
    """``d/dt (x, y, psi, u, v, r)`` for states ``(6, N)``, held angles ``(N,)``, inertial ``wind`` (2, N)."""
    x, y, psi, u, v, r = state
    c, s = np.cos(psi), np.sin(psi)
    wbx, wby = c * wind[0] + s * wind[1], -s * wind[0] + c * wind[1]
    sail, rudder, keel, hull = boat.sail, boat.rudder, boat.keel, boat.hull
    # sail: lever (r_s - l_s cos ds, -l_s sin ds, h_s); v_as = v - w + omega x lever
    cs, ss = np.cos(delta_s), np.sin(delta_s)
    lsx, lsy = sail.r - sail.l * cs, -sail.l * ss
    fsx, fsy = _foil(0.5 * env.rho_air * sail.area, sail.c0, sail.c1, u - wbx - r * lsy, v - wby + r * lsx,
                     -ss, cs)
    # rudder: lever (-r_r - l_r cos dr, -l_r sin dr, -h_r); v_ar = v + omega x lever
    cr, sr = np.cos(delta_r), np.sin(delta_r)
    lrx, lry = -rudder.r - rudder.l * cr, -rudder.l * sr
    frx, fry = _foil(0.5 * env.rho_water * rudder.area, rudder.c0, rudder.c1, u - r * lry, v + r * lrx,
                     -sr, cr)
    # keel: lever (0, 0, -h_k), normal e2, no yaw torque
    fkx, fky = _foil(0.5 * env.rho_water * keel.area, keel.c0, keel.c1, u, v, 0.0, 1.0)
    (qx, qy, _), (lx, ly, _) = hull.resistance_quadratic, hull.resistance_linear
    fx = fsx + frx + fkx - qx * np.abs(u) * u - lx * u
    fy = fsy + fry + fky - qy * np.abs(v) * v - ly * v
    torque = (lsx * fsy - lsy * fsx + lrx * fry - lry * frx
              - hull.rotational_quadratic[2] * np.abs(r) * r - hull.rotational_linear[2] * r)
    return np.stack([c * u - s * v, s * u + c * v, r, (fx + hull.m22 * r * v) / hull.m11,
                     (fy - hull.m11 * r * u) / hull.m22, torque / hull.J33])


def commands(state, psi_r, c_hat, gains, boat, env, wind):
    """``(delta_s, delta_r, c_hat_dot)`` of the heading controller at states ``(6, N)``."""
    _, _, psi, u, v, r = state
    k1, k2, k3, k4 = gains
    error = psi - psi_r
    omega_d = -k1 * np.sin(error)
    law = -k2 * np.sin(error) - k3 * (r - omega_d) - k1 * np.cos(error) * r - c_hat
    rudder = boat.rudder
    speed = np.maximum(np.hypot(u, v), 0.1)
    demand = boat.hull.J33 * law / (0.5 * env.rho_water * rudder.area * rudder.c1 * rudder.r * speed ** 2)
    limit = boat.limits.delta_r_max
    delta_r = np.clip(-0.5 * np.arcsin(np.clip(demand, -1.0, 1.0)), -limit, limit)
    c, s = np.cos(psi), np.sin(psi)
    vax, vay = u - (c * wind[0] + s * wind[1]), v - (-s * wind[0] + c * wind[1])
    beta = np.arctan2(vay, vax)
    limit = boat.limits.delta_s_max  # the peak of the four candidates beta / 2 + k pi / 2 within the travel
    return np.clip(beta / 2, -limit, limit), delta_r, k4 * (r - omega_d)


def run(state0, wind, t_final, dt, reference, gains, boat, env):
    """RK4 at ``dt`` from ``state0`` ``(N, 6)``; the controller sampled at every step; ``reference(t)`` the
    heading reference (rad).  Returns the final states ``(N, 6)``."""
    state, wind = np.array(state0, dtype=float).T, np.asarray(wind, dtype=float).T[:2]
    c_hat = c_hat_dot = np.zeros(state.shape[1])
    for step in range(round(t_final / dt)):
        c_hat = c_hat + dt * c_hat_dot
        delta_s, delta_r, c_hat_dot = commands(state, reference(step * dt), c_hat, gains, boat, env, wind)
        k1 = rhs(state, delta_s, delta_r, boat, env, wind)
        k2 = rhs(state + 0.5 * dt * k1, delta_s, delta_r, boat, env, wind)
        k3 = rhs(state + 0.5 * dt * k2, delta_s, delta_r, boat, env, wind)
        k4 = rhs(state + dt * k3, delta_s, delta_r, boat, env, wind)
        state = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return state.T


def check(count: int = 8, t_final: float = 60.0) -> float:
    """The largest difference (SI units) between this loop and :func:`sailsim.sim.simulate_batch` on the
    Fig. 4 case sampled every step, ``count`` boats with winds from several directions."""
    import dataclasses
    from pathlib import Path

    from sailsim.control import scenario_controller
    from sailsim.io import load_scenario
    from sailsim.physics.frames import wind_velocity
    from sailsim.sim import simulate_batch

    dt = 0.05
    case = load_scenario(Path(__file__).resolve().parents[1] / "examples" / "step_response.toml")
    control = dataclasses.replace(case.control, sampling=1.0 / dt)
    wind = wind_velocity(case.wind.speed, np.linspace(-0.5, 0.5, count))
    state0 = np.tile([case.initial[n] for n in ("x", "y", "psi", "u", "v", "r")], (count, 1))
    engine = simulate_batch("3dof", case.boat, state0, t_final=t_final, dt=dt, wind=wind,
                            controller=scenario_controller(control, None, case.boat, case.environment)).final
    reference = control.reference
    naive = run(state0, wind, t_final, dt, lambda t: reference.headings[int(t >= reference.times[1])],
                (control.k1, control.k2, control.k3, control.k4), case.boat, case.environment)
    return float(np.abs(naive - engine).max())


if __name__ == "__main__":
    print(f"largest difference from the engine over 60 s: {check():.3g}")
