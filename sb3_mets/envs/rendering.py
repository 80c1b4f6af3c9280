"""Pictures of a METS episode in the manner of the paper's Fig. 10 (matplotlib, Agg canvas)."""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import ESCAPING, METSCore

__all__ = ["MARKS", "METSRenderer", "draw_map", "episode_lines", "uav_marker_positions"]

_TEXT = 9  # points: the size of every label, legible when a picture is shown at half its size (Fig. 10's 2 × 2)
_SIDE = 3.2  # inches right of the map: the belief key and the legend
_UAV_COLOURS = ("black", "magenta", "blue", "lime", "cyan", "saddlebrown", "purple", "olive")  # no orange: targets


def uav_marker_positions(cells: np.ndarray, radius: float = 0.28) -> np.ndarray:
    """Where to draw each UAV's marker: its cell's centre, or, for UAVs that share a cell (allowed:
    docs/environment.md, "One step"), spread on a circle of ``radius`` cells around the centre, in agent order,
    so that each one shows."""
    cells = np.asarray(cells, dtype=float)
    out = cells.copy()
    _, which, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    which = np.asarray(which).reshape(-1)
    for group in np.flatnonzero(counts > 1):
        members = np.flatnonzero(which == group)
        angles = np.pi / 2 + 2 * np.pi * np.arange(len(members)) / len(members)
        out[members] += radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return out


#: the belief key's label
BELIEF_LABEL = "belief b: probability of a target (0.5: unknown)"
#: the labels of the marks :func:`draw_map` draws (a legend's order), the UAVs' (``uav_0``, ...) after them
MARKS = (
    "not yet scanned",
    "obstacle (known)",
    "obstacle (unknown)",
    "target (unfound)",
    "target (found)",
    "target (escaping)",
    "target's escape (from ☆)",
)
#: how the cells not yet scanned this episode are drawn: hatched, dark grey (a legend entry "not yet scanned")
UNSCANNED = {"hatch": "///", "edgecolor": "0.45", "facecolor": "none", "linewidth": 0.0}


def episode_lines(m: dict) -> list[str]:
    """The episode's statistics so far (``core.metrics(i)``) as two lines of text, under a picture's title."""
    return [
        f"reward {m['episode_reward']:.1f}   coverage {m['coverage_rate']:.2f}   false alarms {m['false_alarms']}",
        f"first searches {m['first_searches']}   searches again {m['searches_again']}   collisions {m['collisions']}",
    ]


def draw_map(ax, core: METSCore, i: int, history: list[tuple[np.ndarray, np.ndarray]], text: float = _TEXT):
    """Draw copy ``i`` of ``core`` into the matplotlib axes ``ax``: belief shading, the cells not yet scanned
    (hatched), obstacles, targets and their moves, UAVs and their trails, axis labels in cells; every kind of mark
    labelled for a legend. ``text``: the tick and axis labels' size (points). Returns the belief shading (an
    ``AxesImage``: a colour key's mappable). Every array is copied: the axes keep this step's picture."""
    from matplotlib.collections import PolyCollection
    from matplotlib.ticker import MaxNLocator

    nx, ny = core.nx, core.ny
    belief = np.array(core.grid(core.tepm.belief)[i])
    # belief shading: white = prior (unknown), blue = no target, red = target likely; y ("up") upward
    shading = ax.imshow(
        belief.T, origin="lower", cmap="RdBu_r", vmin=0.0, vmax=1.0, alpha=0.55, extent=(-0.5, nx - 0.5, -0.5, ny - 0.5)
    )
    ax.set_xlim(-0.5, nx - 0.5)
    ax.set_ylim(-0.5, ny - 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # cells are integers: no 2.5 on a grid
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.tick_params(labelsize=text)
    ax.set_xlabel("x (cells)", fontsize=text)
    ax.set_ylabel("y (cells)", fontsize=text)
    ax.set_xticks(np.arange(-0.5, nx, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, ny, 1), minor=True)
    ax.grid(which="minor", color="0.85", linewidth=0.4)
    ax.tick_params(which="minor", length=0)
    sx, sy = np.nonzero(~np.asarray(core.grid(core.scanned)[i]))
    squares = [[(x - 0.5, y - 0.5), (x + 0.5, y - 0.5), (x + 0.5, y + 0.5), (x - 0.5, y + 0.5)] for x, y in zip(sx, sy)]
    unscanned = PolyCollection(squares, label="not yet scanned", zorder=1.5, **UNSCANNED)
    if hasattr(unscanned, "set_hatch_linewidth"):  # matplotlib >= 3.10; older ones draw rcParams["hatch.linewidth"]
        unscanned.set_hatch_linewidth(0.8)
    ax.add_collection(unscanned, autolim=False)
    true_obs = np.asarray(core.grid(core.obstacles.true)[i])
    known = np.asarray(core.grid(core.obstacles.known)[i])
    ox, oy = np.nonzero(true_obs & known)
    ax.scatter(ox, oy, marker="D", s=60, c="green", label="obstacle (known)")
    ux, uy = np.nonzero(true_obs & ~known)
    ax.scatter(ux, uy, marker="D", s=60, facecolors="none", edgecolors="green", label="obstacle (unknown)")
    # targets and their moves
    if history:
        tpaths = np.stack([h[1] for h in history])  # (steps, T, 2)
        labelled = False
        for j in range(tpaths.shape[1]):
            path = tpaths[:, j]
            moved = np.any(path != path[0], axis=1)
            if moved.any():
                label = "" if labelled else "target's escape (from ☆)"
                ax.plot(path[:, 0], path[:, 1], color="orange", linewidth=1.2, alpha=0.9, label=label)
                ax.scatter(path[0, 0], path[0, 1], marker="*", s=60, facecolors="none", edgecolors="orange")
                labelled = True
    txy = np.array(core.targets.xy[i])
    found = np.array(core.targets.found[i])
    escaping = np.array(core.targets.state[i]) == ESCAPING
    for mask, colour, label in (
        (~found & ~escaping, "gold", "target (unfound)"),
        (found & ~escaping, "red", "target (found)"),
        (escaping, "orange", "target (escaping)"),
    ):
        if mask.any():
            ax.scatter(txy[mask, 0], txy[mask, 1], marker="*", s=160, c=colour, edgecolors="k", linewidths=0.5, label=label)
    # UAVs and their trails
    if history:
        upaths = np.stack([h[0] for h in history])  # (steps, U, 2)
        for u in range(upaths.shape[1]):
            colour = _UAV_COLOURS[u % len(_UAV_COLOURS)]
            ax.plot(upaths[:, u, 0], upaths[:, u, 1], color=colour, linewidth=1.6, alpha=0.8)
    uxy = uav_marker_positions(core.uav_xy[i])
    for u in range(uxy.shape[0]):
        colour = _UAV_COLOURS[u % len(_UAV_COLOURS)]
        ax.scatter(uxy[u, 0], uxy[u, 1], marker="^", s=110, c=colour, edgecolors="white", linewidths=0.6, label=f"uav_{u}")
    return shading


class METSRenderer:
    """Draws one copy of a core: belief shading, obstacles, targets and their moves, UAVs and their trails.

    :param config: the scenario
    :param human: show the picture in a matplotlib window as well as returning it
    :param dpi: resolution of the picture
    """

    def __init__(self, config: METSConfig, human: bool = False, dpi: int = 80) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.config = config
        self.human = human
        nx, ny = config.grid_size
        scale = 6.0 / max(nx, ny)
        self.fig = Figure(figsize=(max(nx * scale, 3.0) + _SIDE, max(ny * scale, 3.0) + 1.5), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self._window = None

    def draw(self, core: METSCore, i: int, history: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """Draw copy ``i`` of ``core``; ``history`` holds (UAV cells, target cells) per step since reset."""
        cfg = self.config
        fig = self.fig
        fig.clear()
        w, h = fig.get_size_inches()
        # the map (its axis labels left of and below it); its key and legend on the right
        left, bottom, width, height = 0.65 / w, 0.7 / h, (w - _SIDE - 0.15) / w, (h - 1.5) / h
        ax = fig.add_axes((left, bottom, width, height))
        shading = draw_map(ax, core, i, history)
        key = fig.add_axes((left + width + 0.12 / w, bottom, 0.15 / w, height))
        fig.colorbar(shading, cax=key, ticks=[0.0, 0.25, 0.5, 0.75, 1.0])
        key.set_ylabel(BELIEF_LABEL, fontsize=_TEXT)
        key.tick_params(labelsize=_TEXT)
        m = core.metrics(i)
        fig.suptitle(f"step {m['length']}/{cfg.max_steps}   " + "\n".join(episode_lines(m)), fontsize=_TEXT + 1)
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(left + width + 0.95 / w, bottom + height),
            bbox_transform=fig.transFigure,
            fontsize=_TEXT,
            frameon=False,
            markerscale=0.7,
        )
        self.canvas.draw()
        image = np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
        if self.human:
            self._show(image)
        return image

    def _show(self, image: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots()
            ax.axis("off")
            self._window = (fig, ax.imshow(image))
        else:
            self._window[1].set_data(image)
        self._window[0].canvas.draw_idle()
        plt.pause(0.001)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
