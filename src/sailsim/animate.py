"""An animation of a run: the boat sailing its track with its sail and rudder, the wind at the boat.

:func:`animate` writes a GIF (Pillow, which matplotlib ships with) or an MP4 (needs ``ffmpeg`` on the
PATH).  matplotlib is imported inside the function and only its object-oriented API is used (a
:class:`matplotlib.figure.Figure` on the Agg canvas): no display, no pyplot state.

The map is East right, North up (inertial North-West-Up: ``east = -y``, ``north = x``).  The boat is
drawn enlarged (``scale`` times, so that it shows on a course of hundreds of metres): a hull outline
from the transom at the rudder stock to a bow ``1.3 r_r`` forward of G (the default boat's waterline
length), the sail from the mast (``r_s`` forward of G) along ``-i_s`` at
``delta_s``, the rudder from its stock (``r_r`` aft of G) along ``-i_r`` at ``delta_r`` (both angles
drawn 1:1, in the body frame of design.md: positive swings the boom or the blade's trailing edge to
starboard).
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np

from .control.guidance import MODES

__all__ = ["animate", "writer_for"]


def writer_for(path, fps: float):
    """A function writing a list of RGBA frames ``(h, w, 4)`` to ``path`` by its suffix: ``.gif`` (Pillow,
    which matplotlib ships with) or ``.mp4`` (``ffmpeg``, H.264); a ValueError for another suffix, a
    RuntimeError for ``.mp4`` without ``ffmpeg`` on the PATH."""
    suffix = Path(path).suffix.lower()
    if suffix == ".gif":
        def gif(frames):
            from PIL import Image

            # one palette for all frames, from the first and the last (the still figure, the boat, the trail)
            both = np.concatenate([frames[0][..., :3], frames[-1][..., :3]])
            palette = Image.fromarray(both).quantize(method=Image.Quantize.FASTOCTREE)
            images = [Image.fromarray(frame[..., :3]).quantize(palette=palette, dither=Image.Dither.NONE)
                      for frame in frames]
            images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        return gif
    if suffix == ".mp4":
        ffmpeg = shutil.which("ffmpeg")
        if ffmpeg is None:
            raise RuntimeError("an MP4 animation needs ffmpeg on the PATH; write a .gif instead")

        def mp4(frames):
            height, width = frames[0].shape[:2]
            command = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s",
                       f"{width}x{height}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p",
                       "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", str(path)]
            subprocess.run(command, input=b"".join(frame.tobytes() for frame in frames), check=True)
        return mp4
    raise ValueError(f"{path}: an animation is a .gif or an .mp4 file")


def _body_to_map(x, y, psi, points):
    """Map coordinates ``(east, north)`` of body points ``(k, 2)`` (x forward, y to port) of a boat at
    ``(x, y)`` (North, West, m) heading ``psi`` (rad)."""
    c, s = math.cos(psi), math.sin(psi)
    north = x + c * points[:, 0] - s * points[:, 1]
    west = y + s * points[:, 0] + c * points[:, 1]
    return -west, north


def animate(result, path, fps: float = 10.0, max_frames: int = 200, scale: float | None = None,
            dpi: float = 80.0, progress=None) -> Path:
    """Write the animation of ``result`` (a :class:`sailsim.sim.Result` with its scenario) to ``path``
    (``.gif`` or ``.mp4``, see :func:`writer_for`) and return the path.

    At most ``max_frames`` frames, evenly spaced output rows, shown at ``fps`` frames per second (the
    time speed-up is in the title).  ``scale``: how many times the boat is enlarged (default: so that
    its hull is 10 % of the course's extent, at least 1); ``dpi``: pixels per inch of the 7 x 7 inch frames.
    With a mission, its marks are drawn (labelled by their index from 0, as the trajectory's ``waypoint``)
    and the guidance mode and active mark are shown.  ``progress(done, total)`` is called as frames are
    written.  The layout is computed once, on the first frame, then kept (each frame only moves artists).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    writer = writer_for(path, fps)
    boat = result.scenario.boat
    mission = getattr(result.scenario, "mission", None)
    east, north, t = -result["y"], result["x"], result.t
    marks = np.array(mission.waypoints, dtype=float) if mission is not None else np.zeros((0, 2))
    all_east, all_north = np.concatenate([east, -marks[:, 1]]), np.concatenate([north, marks[:, 0]])
    span = np.ptp(all_east), np.ptp(all_north)  # of the track and the marks (m)
    stern, bow = -boat.rudder.r, 1.3 * boat.rudder.r  # hull glyph: transom at the rudder stock (m)
    length = bow - stern
    scale = scale or max(1.0, 0.1 * max(*span, 10.0) / length)
    beam = 0.13 * length
    hull = scale * np.array([[bow, 0.0], [0.3 * bow, beam], [stern, 0.8 * beam], [stern, -0.8 * beam],
                             [0.3 * bow, -beam], [bow, 0.0]])
    boom, blade = 0.55 * length * scale, 0.18 * length * scale
    rows = np.unique(np.linspace(0, len(t) - 1, min(max_frames, len(t))).round().astype(int))

    fig = Figure(figsize=(7, 7), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(east, north, color="tab:blue", lw=0.8, alpha=0.25)
    for k, (mark_north, mark_west) in enumerate(marks):
        ax.add_patch(Circle((-mark_west, mark_north), mission.radius, fill=False, color="tab:red", lw=1.2))
        ax.annotate(
            str(k), (-mark_west, mark_north), xytext=(7, 7), textcoords="offset points", color="tab:red"
        )
    margin = 0.08 * max(*span, 10.0) + 2 * length * scale
    ax.set_xlim(all_east.min() - margin, all_east.max() + margin)
    ax.set_ylim(all_north.min() - margin, all_north.max() + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.grid(True, alpha=0.3)
    speedup = (t[rows[1]] - t[rows[0]]) * fps if len(rows) > 1 else 1.0
    ax.set_title(f"{Path(path).stem}: {speedup:.0f}x real time, boat drawn {scale:.0f}x")
    moving = dict(animated=True)  # drawn on a copy of the still figure, frame by frame (blitting)
    trail, = ax.plot([], [], color="tab:blue", lw=1.5, **moving)
    body, = ax.fill([], [], color="white", ec="black", lw=1.2, zorder=3, **moving)
    sail, = ax.plot([], [], color="tab:orange", lw=2.5, zorder=4, **moving)
    rudder, = ax.plot([], [], color="black", lw=2.0, zorder=4, **moving)
    label = ax.text(0.02, 0.02, "", transform=ax.transAxes, fontsize="small", va="bottom", **moving)
    wind = ax.annotate("", xy=(0.9, 0.9), xytext=(0.9, 0.9), xycoords="axes fraction",
                       arrowprops=dict(arrowstyle="-|>", color="black", lw=2), **moving)
    wind_label = ax.text(0.9, 0.78, "", transform=ax.transAxes, ha="center", fontsize="small", **moving)

    def draw(i):
        x, y, psi = result["x"][i], result["y"][i], result["psi"][i]
        trail.set_data(east[:i + 1], north[:i + 1])
        body.set_xy(np.stack(_body_to_map(x, y, psi, hull), axis=1))
        delta_s, delta_r = result["delta_s"][i], result["delta_r"][i]
        mast, stock = scale * boat.sail.r, -scale * boat.rudder.r
        sail.set_data(*_body_to_map(x, y, psi, np.array(
            [[mast, 0.0], [mast - boom * math.cos(delta_s), -boom * math.sin(delta_s)]])))
        rudder.set_data(*_body_to_map(x, y, psi, np.array(
            [[stock, 0.0], [stock - blade * math.cos(delta_r), -blade * math.sin(delta_r)]])))
        direction = result["twd"][i]  # the wind blows towards direction + pi: East = sin, North = -cos
        dx, dy = 0.07 * math.sin(direction), -0.07 * math.cos(direction)
        wind.set_position((0.9 - dx, 0.9 - dy))  # the tail
        wind.xy = (0.9 + dx, 0.9 + dy)  # the head
        wind_label.set_text(f"wind {result['tws'][i]:.1f} m/s")
        text = f"t = {t[i]:.0f} s, speed {result['speed'][i]:.2f} m/s"
        if mission is not None:
            index = int(result["waypoint"][i])
            text += f", {MODES[int(result['mode'][i])]}, " + (
                f"to mark {index}" if index < len(marks) else "done"
            )
        label.set_text(text)
        return trail, body, sail, rudder, label, wind, wind_label

    canvas.draw()  # the still figure (axes, track, marks), laid out once
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for done, i in enumerate(rows, start=1):
        canvas.restore_region(background)
        for artist in draw(i):
            ax.draw_artist(artist)
        frames.append(np.array(canvas.buffer_rgba()))
        if progress:
            progress(done, len(rows))
    writer(frames)
    return Path(path)
