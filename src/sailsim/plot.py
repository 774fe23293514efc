"""Figures, drawn headless: each function draws one PNG file from a result and returns its path.

matplotlib is imported inside the functions, and only its object-oriented, non-interactive API is used
(:class:`matplotlib.figure.Figure` with the Agg canvas): no display is needed and no global backend or
pyplot state is touched.  Values are SI and rad in the results; the figures show degrees where a reader
expects them, and say so on the axes.

- :func:`plot_track`: a run's path on a map (East right, North up), its heading drawn along it and the
  true wind arrow; with a mission, its marks and the tacks and gybes; the heel below it (4-DOF, 6-DOF);
- :func:`plot_step_response`: heading and reference, speed, rudder and sail angles over time (Fig. 4);
- :func:`plot_polar`: the speed polar on polar axes, bow up, wind angle clockwise (Fig. 3).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .io import writing

__all__ = ["plot_track", "plot_step_response", "plot_polar"]


def _figure(**kwargs):
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kwargs)


def _save(fig, path, **options) -> Path:
    with writing(path) as path:
        fig.savefig(path, dpi=100, **options)
    return path


def plot_track(result, path, arrows: int = 12) -> Path:
    """The path of ``result`` (a :class:`sailsim.sim.Result`) with ``arrows`` heading arrows along it, start
    and end marked, and the true wind as an arrow in the corner (its speed in the legend; the wind at t = 0
    when it changes); with a mission (``result.scenario.mission``) its marks (circles of the arrival radius,
    labelled by their index in ``waypoints`` from 0, as the trajectory's ``waypoint`` column), tacks and
    gybes; for the 4-DOF and 6-DOF models, the heel over time below the map."""
    east, north = -result["y"], result["x"]
    psi = result["psi"]
    heeled = "phi" in result.columns  # 4-DOF and 6-DOF: the heel over time in a strip below the map
    fig = _figure(figsize=(7, 8.0 if heeled else 6.5))
    ax, heel = fig.subplots(2, 1, height_ratios=(5, 1)) if heeled else (fig.add_subplot(), None)
    ax.plot(east, north, color="tab:blue", lw=1.5, label="path of G")
    if getattr(result.scenario, "mission", None) is not None:
        _draw_mission(ax, result, result.scenario.mission)
    every = slice(None, None, max(1, len(east) // arrows))
    ax.quiver(east[every], north[every], -np.sin(psi[every]), np.cos(psi[every]), color="tab:orange",
              angles="xy", pivot="tail", scale=14, width=0.006, label="heading (bow direction)")
    ax.plot(east[0], north[0], "o", color="tab:green", label="start")
    ax.plot(east[-1], north[-1], "s", color="tab:red", label="end")
    tws, direction = float(result["tws"][0]), float(result["twd"][0])
    if (
        tws > 0
    ):  # where the wind blows to: -(cos, sin)(direction) in North-West, i.e. East = sin, North = -cos
        dx, dy = 0.08 * math.sin(direction), -0.08 * math.cos(direction)
        ax.annotate("", xy=(0.12 + dx, 0.88 + dy), xytext=(0.12 - dx, 0.88 - dy), xycoords="axes fraction",
                    arrowprops=dict(arrowstyle="-|>", color="black", lw=2))
        ax.plot([], [], color="black", lw=2, label=_wind_label(result))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.set_title(f"Track over {float(result.t[-1]):.0f} s")
    ax.grid(True, alpha=0.3)
    if heeled:
        heel.plot(result.t, np.degrees(result["phi"]), color="tab:blue")
        heel.set_xlabel("time (s)")
        heel.set_ylabel("heel (deg)")
        heel.set_title(r"heel $\phi$, positive to starboard", fontsize="small")
        heel.grid(True, alpha=0.3)
    if getattr(result.scenario, "mission", None) is None:
        ax.legend(loc="lower right", fontsize="small")
    else:  # a course fills the map: the legend goes beside it
        fig.set_figwidth(9.5)
        fig.legend(*ax.get_legend_handles_labels(), loc="outside right center", fontsize="small")
    return _save(fig, path)


def _wind_label(result) -> str:
    """The true wind arrow's legend: its speed, and, when the wind changes during the run, that the arrow is
    the wind at t = 0 and the range of speeds."""
    tws, twd = result["tws"], result["twd"]
    if np.ptp(tws) < 1e-9 and np.ptp(np.unwrap(twd)) < 1e-9:
        return f"true wind {tws[0]:.1f} m/s (arrow: where it blows)"
    return (f"true wind at t = 0: {tws[0]:.1f} m/s (arrow: where it blows);\n"
            f"{tws.min():.1f} to {tws.max():.1f} m/s over the run")


def _draw_mission(ax, result, mission) -> None:
    """The marks of ``mission`` and the tacks and gybes of ``result`` (:mod:`sailsim.analysis.mission`)
    on ``ax``."""
    from matplotlib.patches import Circle

    from .analysis.mission import manoeuvres

    for k, (north, west) in enumerate(mission.waypoints):
        ax.add_patch(
            Circle(
                (-west, north),
                mission.radius,
                fill=False,
                color="tab:red",
                lw=1.2,
                label="mark: its index in waypoints\n(the CSV's waypoint), arrival radius"
                if k == 0
                else None,
            )
        )
        ax.annotate(str(k), (-west, north), xytext=(7, 7), textcoords="offset points", color="tab:red")
    east, north = -result["y"], result["x"]
    tacks, gybes = manoeuvres(result)
    ax.plot(east[tacks], north[tacks], "x", color="black", ms=8, mew=1.5, label=f"tack ({len(tacks)})")
    if len(gybes):
        ax.plot(
            east[gybes], north[gybes], "+", color="tab:purple", ms=10, mew=1.5, label=f"gybe ({len(gybes)})"
        )


def plot_step_response(result, path, metrics=()) -> Path:
    """Heading ``psi`` and reference ``psi_ref`` (deg), speed over ground (m/s), rudder and sail angles (deg)
    over time (s) for a run of the heading controller; each :class:`StepMetrics` of ``metrics`` is marked
    (the step's time as a line, its overshoot and settling time above the heading panel)."""
    t = result.t
    fig = _figure(figsize=(8, 8))
    heading, speed, angles = fig.subplots(3, 1, sharex=True)
    heading.plot(t, np.degrees(result["psi"]), label=r"heading $\psi$")
    heading.plot(t, np.degrees(result["psi_ref"]), "--", color="black", label=r"reference $\psi_r$")
    notes = []
    for m in metrics:
        settled = (
            f"settles in {m.settling_time:.1f} s" if math.isfinite(m.settling_time) else "does not settle"
        )
        heading.axvline(m.t_step, color="gray", lw=0.8)
        notes.append(
            f"step at {m.t_step:g} s: overshoot {math.degrees(m.overshoot):.1f} deg "
            f"({100 * m.overshoot_fraction:.1f} %), {settled} (2 % band, {math.degrees(m.band):.1f} deg)"
        )
    heading.set_title("; ".join(notes), fontsize="small")
    heading.set_ylabel("heading (deg)")
    speed.plot(t, result["speed"], color="tab:green", label="speed over ground")
    speed.set_ylabel("speed (m/s)")
    angles.plot(t, np.degrees(result["delta_r"]), color="tab:red", label=r"rudder $\delta_r$")
    angles.plot(t, np.degrees(result["delta_s"]), color="tab:purple", label=r"sail $\delta_s$")
    if "phi" in result.columns:  # 4-DOF and 6-DOF
        angles.plot(t, np.degrees(result["phi"]), color="tab:blue", label=r"heel $\phi$")
    angles.set_ylabel("angle (deg)")
    angles.set_xlabel("time (s)")
    for ax, where in ((heading, "center right"), (speed, "lower right"), (angles, "lower right")):
        ax.grid(True, alpha=0.3)
        ax.legend(loc=where, fontsize="small")
    scenario = result.scenario
    if scenario is not None:
        fig.suptitle(
            f"Heading step response: true wind {scenario.wind.speed:g} m/s from "
            f"{math.degrees(scenario.wind.direction):g}\N{DEGREE SIGN} (0: North), {scenario.model} model"
        )
    return _save(fig, path)


def plot_polar(polar, path, optimal=None, title: str | None = None) -> Path:
    """The speed polar (m/s) against ``|twa|`` (deg; bow up, angles clockwise, 0-180 deg).

    For each wind speed of ``polar`` (a :class:`sailsim.analysis.polar.Polar`) its envelope; with one wind
    speed and the runs at hand, also one thin curve per sail angle (its valid runs); ``optimal``, a polar
    made with the optimal sail rule, dashed."""
    from matplotlib import colormaps

    fig = _figure(figsize=(8.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_thetamin(0)
    ax.set_thetamax(180)
    speeds = np.unique(polar["tws"])
    cases = polar.cases
    if len(speeds) == 1 and cases is not None and np.isfinite(cases["sail"]).any():
        sails = np.unique(cases["sail"][np.isfinite(cases["sail"])])
        colors = colormaps["viridis"](np.linspace(0.0, 0.9, len(sails)))
        for sail, color in zip(sails, colors):
            rows = cases["sail"] == sail
            speed = np.where(cases["valid"][rows] > 0, cases["speed"][rows], np.nan)
            ax.plot(np.abs(cases["twa"][rows]), speed, color=color, lw=0.9,
                    label=f"sail $|\\delta_s|$ = {math.degrees(sail):.0f}\N{DEGREE SIGN}")
    for k, tws in enumerate(speeds):
        rows = polar["tws"] == tws
        style = dict(color="black", lw=2.2) if len(speeds) == 1 else dict(color=f"C{k}", lw=2.0)
        ax.plot(np.abs(polar["twa"][rows]), polar["speed"][rows], **style,
                label=f"envelope over sail angles, tws {tws:g} m/s")
        if optimal is not None:
            rows = optimal["tws"] == tws
            ax.plot(
                np.abs(optimal["twa"][rows]),
                optimal["speed"][rows],
                "--",
                lw=1.8,
                color="tab:red" if len(speeds) == 1 else f"C{k}",
                label=f"optimal sail rule, tws {tws:g} m/s",
            )
    ax.set_thetagrids(range(0, 181, 30), [f"{a}\N{DEGREE SIGN}" for a in range(0, 181, 30)])
    ax.set_rlabel_position(0)
    ax.annotate(
        "boat speed (m/s)",
        xy=(0.0, 0.5 * ax.get_rmax()),
        xytext=(-48, 0),
        textcoords="offset points",
        rotation=90,
        ha="center",
        va="center",
    )
    ax.text(math.radians(135), 1.22 * ax.get_rmax(), "true wind angle\noff the bow", ha="center", va="center")
    ax.set_title(title or "Speed polar, true wind from the top", pad=14)
    # the legend just right of the half disk and its labels (a figure legend would leave the width of the
    # other half of the disk between them), the file cropped to what is drawn
    fig.set_layout_engine("none")
    fig.draw_without_rendering()
    drawn = [ax.patch, *ax.get_xticklabels(), *ax.texts]  # the half disk, its angle labels, the axis title
    right = fig.transFigure.inverted().transform((max(a.get_window_extent().x1 for a in drawn), 0.0))[0]
    fig.legend(loc="center left", bbox_to_anchor=(right + 0.01, 0.5), fontsize="small")
    return _save(fig, path, bbox_inches="tight", pad_inches=0.15)
