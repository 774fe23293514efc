"""sailsim: models, simulation and control of robotic sailboats.

Built from Saoud, Hua, Plumet and Ben Amar, "Modeling and Control Design of a Robotic Sailboat".
Conventions (``docs/conventions.md``): SI units and radians; inertial frame North-West-Up; body frame at
G, x forward, y to port, z up; heading psi counter-clockwise from North.

The names here are the ones most programs need: reading and building scenarios (:func:`load_scenario`,
:func:`scenario_from_dict`, :class:`Scenario` and its parts, :func:`point_of_sail`), running them
(:func:`simulate`, a :class:`Result`) and the default boat.  Many scenarios at once:
:func:`sailsim.sim.simulate_scenarios`.

>>> import sailsim
>>> result = sailsim.simulate(sailsim.load_scenario("examples/beam_reach.toml"))  # doctest: +SKIP
>>> result.to_csv("trajectory.csv")  # doctest: +SKIP
"""

import importlib

#: Where each public name lives: imported on first use, so that ``import sailsim`` (and the command line,
#: which catches a Ctrl-C from its first line on) loads NumPy and SciPy only when they are needed.
_HOMES = {
    "point_of_sail": "builders",
    **dict.fromkeys(["InputError", "load_boat", "load_scenario", "scenario_from_dict", "scenario_to_toml"],
                    "io"),
    **dict.fromkeys(["Boat", "Current", "Environment", "GustyWind", "Hull", "Keel", "Limits", "Rudder",
                     "Sail", "ScheduledWind", "SixDof", "TidalCurrent", "Wind"], "params"),
    "DEFAULT_BOAT": "presets",
    **dict.fromkeys(["Actuators", "HeadingControl", "HeadingReference", "Mission", "OpenLoop", "Scenario",
                     "Solver"], "scenario"),
    **dict.fromkeys(["Result", "simulate"], "sim"),
}


#: The names imported on first use and kept here (:func:`__getattr__`): copies, left out of the keys of
#: stored JAX programs (:mod:`sailsim.sim.programs`).
_MEMOS = tuple(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'sailsim' has no attribute {name!r}")
    value = globals()[name] = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])


__all__ = [
    # files and validation
    "InputError", "load_boat", "load_scenario", "scenario_from_dict", "scenario_to_toml",
    # the scenario and its parts
    "Scenario", "OpenLoop", "HeadingControl", "HeadingReference", "Mission", "Actuators", "Solver",
    "Environment", "Wind", "GustyWind", "ScheduledWind", "Current", "TidalCurrent",
    # the boat
    "Boat", "Sail", "Rudder", "Keel", "Hull", "Limits", "SixDof", "DEFAULT_BOAT",
    # building and running
    "point_of_sail", "simulate", "Result",
]
__version__ = "0.1.0"
