"""What RK45's steps say about a run that it cannot finish well: stiff, rough, or too slow for its budget.

Both engines watch each accepted step with :func:`watch` (any array namespace: the compiled engine runs it
traced), on a :data:`FIELDS` vector carried through the run, and stop with :func:`message` at a verdict:

- **stiff** (:data:`STIFF`), Hairer's DOPRI5 test (Hairer, Norsett and Wanner, *Solving Ordinary
  Differential Equations I*, 2nd ed., Springer 1993, section IV.2 and the DOPRI5 code of its appendix).
  The two last stages of a Dormand-Prince step are both evaluated at ``t + h``, at ``y_new`` and at the
  sixth stage's point ``y_stage``, so ``h rho = h ||f(t+h, y_new) - f(t+h, y_stage)|| / ||y_new - y_stage||``
  estimates ``h |lambda|`` for the Jacobian's dominant eigenvalue (:func:`h_rho`).  Steps held by the
  method's stability region, not its accuracy, sit at the region's edge (about 3.3 on the negative real
  axis): past 3.25 on 15 accepted steps, with fewer than 6 below in a row between them, counted from every
  1000th accepted step, the problem is stiff and an implicit method (LSODA, BDF, Radau) does it in far
  fewer steps.  The run stops when that costs: at least :data:`COSTLY` more steps to go at the last one's
  size than at ``[solver] max_step`` (tens of seconds on the NumPy engine); a stiff run with fewer to go
  (the default boat's yaw and sway modes hold 0.4 s steps so, near a max_step of 0.5 s) finishes, its
  streak counted afresh.
- **rough** (:data:`ROUGH`): over :data:`WINDOW` tries, either more rejected than accepted, or most
  accepted steps far finer than smooth dynamics need.  For a smooth right-hand side the local error
  scales as ``h^5``, so the step tried after a rejection (``0.9 err^(-1/5)`` of the last, Hairer, Norsett
  and Wanner section II.4) passes and rejections stay below acceptances.  And a smooth mode ``lambda``
  alone holds the step where the pair's error estimate, ``C (h lambda)^5`` of the state (``C`` of
  :func:`error_constant`, from the tableau), reaches ``rtol``: ``h |lambda| = (rtol / C)^(1/5)``
  (about 1 at the default rtol, as the examples' steps show); steps a hundred times finer than that and
  than ``max_step`` are held by what the Jacobian does not see.  Either way the right-hand side is not
  smooth at the step's scale (a controller switching at every step, as saturated high gains chatter, or a
  forcing far faster than the boat) and RK45 grinds on at a few steps per switch.
- **pace** (:data:`PACE`): at the pace of the last :data:`WINDOW` tries (simulated seconds a try), the rest
  of the run needs more tries than the step budget ``[solver] max_steps`` has left: certain to stop at the
  budget, the run stops now rather than after hours.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["FIELDS", "OK", "STIFF", "ROUGH", "PACE", "EVENTS", "EDGE", "STREAK", "RELIEF", "EVERY", "WINDOW",
           "COSTLY", "FINER", "dopri5", "error_constant", "start", "h_rho", "smooth_h_lambda", "watch",
           "message"]

#: The watched counts, in the carried vector's order: accepted steps, DOPRI5's streak past the edge and
#: steps below it in a row, then the tries and accepted steps at the start of the present window, the
#: time (s) at its start, and the window's accepted steps :data:`FINER` than smooth dynamics need.
FIELDS = ("accepted", "streak", "relief", "window_tries", "window_accepted", "window_t", "window_fine")
#: Verdicts, and the event each ends a run with.
OK, STIFF, ROUGH, PACE = range(4)
EVENTS = {STIFF: "stiff", ROUGH: "rough", PACE: "budget"}
#: DOPRI5's test: ``h rho`` past ``EDGE`` on ``STREAK`` accepted steps, reset after ``RELIEF`` below in a
#: row, switched on at every ``EVERY``-th accepted step (and while a streak runs).
EDGE, STREAK, RELIEF, EVERY = 3.25, 15, 6, 1000
#: Tries (accepted and rejected) over which the share of rejections and the pace are measured.
WINDOW = 1000
#: Steps to go more at the last step's size than at max_step, from which stiffness stops a run.
COSTLY = 10 * WINDOW
#: How many times finer than both ``max_step`` and a smooth mode's step a step is "fine".
FINER = 100.0

@functools.cache
def dopri5():
    """scipy's ``RK45``, the Dormand-Prince pair whose tableau the watch and the compiled integrator read,
    imported at the first use: ``scipy.integrate`` takes some 0.6 s to import, which a process that runs
    only the batched or JAX engines does not need."""
    import scipy.integrate

    return scipy.integrate.RK45


@functools.cache
def _last_stage() -> np.ndarray:
    """The sixth stage's row of the tableau (its node is 1)."""
    return np.asarray(dopri5().A)[-1]


@functools.cache
def error_constant(z: float = 1e-2) -> float:
    """``|E K| / z^5`` of the pair on ``y' = lambda y`` at ``z = h lambda`` small: its error estimate's
    leading coefficient (about 8.05e-4), the estimate about ``error_constant() (h lambda)^5`` of the
    state."""
    tableau = dopri5()
    K = np.zeros(7)
    K[0] = z
    for s in range(1, 6):
        K[s] = z * (1.0 + tableau.A[s, :s] @ K[:s])
    K[6] = z * (1.0 + tableau.B @ K[:6])
    return abs(float(tableau.E @ K)) / z**5


def smooth_h_lambda(rtol):
    """``h |lambda|`` at which a smooth mode's estimated local error reaches ``rtol``."""
    return (rtol / error_constant()) ** 0.2


def start() -> np.ndarray:
    """The watched counts of a run not yet begun, ``(len(FIELDS),)``."""
    return np.zeros(len(FIELDS))


def h_rho(h, K, y_old, y_new, xp=np):
    """``h rho`` of one accepted Dormand-Prince step of ``h`` (s) from ``y_old`` to ``y_new`` ``(m,)``, its
    stages ``K`` ``(7, m)`` (the seventh ``f(t + h, y_new)``); 0 where the two points coincide."""
    y_stage = y_old + h * (xp.asarray(_last_stage()) @ K[:-2])
    distance = xp.sqrt(xp.sum((y_new - y_stage) ** 2))
    spread = xp.sqrt(xp.sum((K[-1] - K[-2]) ** 2))
    return xp.where(distance > 0.0, h * spread / xp.where(distance > 0.0, distance, 1.0), 0.0)


def watch(counts, t, h, tries, hr, run, xp=np):
    """After an accepted step of ``h`` to ``t`` (s), the run's ``tries`` so far, its ``h rho = hr``, for a
    ``run`` of ``(t_final (s), max_steps, max_step (s), rtol)``: the counts carried on and the verdict
    (:data:`OK` or why the run stops; the counts then as measured)."""
    t_final, max_steps, max_step, rtol = run
    accepted, streak, relief, window_tries, window_accepted, window_t, fine = (counts[i] for i in range(7))
    accepted = accepted + 1
    tested = (accepted % EVERY == 0) | (streak > 0)
    past = tested & (hr > EDGE)
    streak = xp.where(past, streak + 1, streak)
    relief = xp.where(past, 0, xp.where(tested, relief + 1, relief))
    stiff = (streak >= STREAK) & ((t_final - t) * (1.0 / h - 1.0 / max_step) > COSTLY)
    reset = (relief >= RELIEF) | ((streak >= STREAK) & ~stiff)  # relieved, or stiff but cheap to finish
    streak, relief = xp.where(reset, 0, streak), xp.where(reset, 0, relief)
    fine = fine + ((FINER * hr < smooth_h_lambda(rtol)) & (FINER * h < max_step))
    tried = tries - window_tries
    full = tried >= WINDOW
    rough = (2 * (accepted - window_accepted) < tried) | (2 * fine > accepted - window_accepted)
    pace = (t - window_t) / xp.where(full, tried, 1.0)  # s a try
    needed = xp.where(pace > 0.0, (t_final - t) / xp.where(pace > 0.0, pace, 1.0), xp.inf)
    verdict = xp.where(stiff, STIFF,
                       xp.where(full & rough, ROUGH,
                                xp.where(full & (tries + needed > max_steps), PACE, OK)))
    renew = full & (verdict == OK)
    counts = xp.stack([accepted, streak, relief, xp.where(renew, tries, window_tries),
                       xp.where(renew, accepted, window_accepted), xp.where(renew, t, window_t),
                       xp.where(renew, 0, fine)])
    return counts, verdict


def message(verdict: int, counts, t: float, tries: int, h: float, hr: float, run) -> str:
    """The one line of a run stopped by ``verdict`` at ``t`` (s) after ``tries``, its last step ``h`` (s) and
    ``h rho = hr``, from the ``counts`` :func:`watch` returned with it (``run`` as for :func:`watch`)."""
    t_final, max_steps = run[:2]
    accepted, _, _, window_tries, window_accepted, window_t, fine = (float(c) for c in counts)
    tried, taken = tries - window_tries, accepted - window_accepted
    if verdict == STIFF:
        return (f"stopped at t = {t:.6g} s: the problem is stiff (the RK45 steps, {h:.3g} s at the end, are "
                f"held by their stability, h|lambda| = {hr:.3g}, on {STREAK} steps: Hairer's DOPRI5 test); "
                f'use [solver] method = "LSODA", "BDF" or "Radau"')
    if verdict == ROUGH:
        cause = (f"RK45 rejected {tried - taken:.0f} of its last {tried:.0f} steps, so the error does not "
                 f"shrink with the step" if 2 * taken < tried else
                 f"{fine:.0f} of its last {taken:.0f} steps were over {FINER:g} times finer than smooth "
                 f"dynamics need (h|lambda| = {hr:.2g} at the end)")
        return (f"stopped at t = {t:.6g} s: {cause}: the right-hand side is not smooth at this scale (a "
                f"controller switching at every step, as saturated high gains chatter, or a forcing far "
                f"faster than the boat); sample the controller ([control] sampling = RATE) or lower its "
                f"gains")
    pace = (t - window_t) / tried
    needed = (t_final - t) / pace if pace > 0 else np.inf
    return (f"stopped at t = {t:.6g} s after {tries} steps: at the pace of its last {tried:.0f}, "
            f"{pace:.3g} s a step, the {t_final - t:.6g} s left need {needed:.3g} steps, more than are left "
            f"of the step budget [solver] max_steps = {max_steps}; the problem may "
            f'be stiff (try [solver] method = "LSODA" or "BDF") or the steps too small')
