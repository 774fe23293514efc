"""sailsim: models, simulation and control of robotic sailboats.

Built from Saoud, Hua, Plumet and Ben Amar, "Modeling and Control Design of a Robotic Sailboat".
Conventions: SI units and radians; inertial frame North-West-Up; body frame at G, x forward,
y to port, z up; heading psi counter-clockwise from North.

>>> import sailsim
>>> result = sailsim.simulate(sailsim.load_scenario("examples/beam_reach.toml"))  # doctest: +SKIP
>>> result.to_csv("trajectory.csv")  # doctest: +SKIP
"""

from .io import InputError, load_boat, load_scenario, scenario_from_dict, scenario_to_toml
from .presets import DEFAULT_BOAT
from .sim import Result, simulate

__all__ = ["InputError", "load_boat", "load_scenario", "scenario_from_dict", "scenario_to_toml",
           "DEFAULT_BOAT", "Result", "simulate"]
__version__ = "0.1.0"
