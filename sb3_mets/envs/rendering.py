"""Pictures of a METS episode in the manner of the paper's Fig. 10 (matplotlib, Agg canvas)."""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import ESCAPING, METSCore

__all__ = ["METSRenderer"]

_UAV_COLOURS = ("black", "magenta", "blue", "lime", "cyan", "saddlebrown", "purple", "olive")  # no orange: targets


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
        self.fig = Figure(figsize=(max(nx * scale, 3.0) + 2.2, max(ny * scale, 3.0) + 1.0), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self._window = None

    def draw(self, core: METSCore, i: int, history: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """Draw copy ``i`` of ``core``; ``history`` holds (UAV cells, target cells) per step since reset."""
        cfg = self.config
        nx, ny = cfg.grid_size
        fig = self.fig
        fig.clear()
        ax = fig.add_axes((0.06, 0.06, 0.68, 0.8))
        belief = core.grid(core.tepm.belief)[i]
        # belief shading: white = prior (unknown), blue = no target, red = target likely; y ("up") upward
        ax.imshow(
            belief.T, origin="lower", cmap="RdBu_r", vmin=0.0, vmax=1.0, alpha=0.55, extent=(-0.5, nx - 0.5, -0.5, ny - 0.5)
        )
        ax.set_xlim(-0.5, nx - 0.5)
        ax.set_ylim(-0.5, ny - 0.5)
        ax.set_xticks(np.arange(-0.5, nx, 1), minor=True)
        ax.set_yticks(np.arange(-0.5, ny, 1), minor=True)
        ax.grid(which="minor", color="0.85", linewidth=0.4)
        ax.tick_params(which="minor", length=0)
        scanned = core.grid(core.scanned)[i]
        sx, sy = np.nonzero(~scanned)
        ax.scatter(sx, sy, s=4, c="0.6", marker=".", linewidths=0, label="not yet scanned")
        true_obs = core.grid(core.obstacles.true)[i]
        known = core.grid(core.obstacles.known)[i]
        ox, oy = np.nonzero(true_obs & known)
        ax.scatter(ox, oy, marker="D", s=60, c="green", label="obstacle (known)")
        ux, uy = np.nonzero(true_obs & ~known)
        ax.scatter(ux, uy, marker="D", s=60, facecolors="none", edgecolors="green", label="obstacle (unknown)")
        # targets and their moves
        if history:
            tpaths = np.stack([h[1] for h in history])  # (steps, T, 2)
            for j in range(tpaths.shape[1]):
                path = tpaths[:, j]
                moved = np.any(path != path[0], axis=1)
                if moved.any():
                    ax.plot(path[:, 0], path[:, 1], color="orange", linewidth=1.2, alpha=0.9)
                    ax.scatter(path[0, 0], path[0, 1], marker="*", s=60, facecolors="none", edgecolors="orange")
        txy = core.targets.xy[i]
        found = core.targets.found[i]
        escaping = core.targets.state[i] == ESCAPING
        for mask, colour, label in (
            (~found & ~escaping, "gold", "target (unfound)"),
            (found & ~escaping, "red", "target (found)"),
            (escaping, "orange", "target (escaping)"),
        ):
            if mask.any():
                ax.scatter(
                    txy[mask, 0], txy[mask, 1], marker="*", s=160, c=colour, edgecolors="k", linewidths=0.5, label=label
                )
        # UAVs and their trails
        if history:
            upaths = np.stack([h[0] for h in history])  # (steps, U, 2)
            for u in range(upaths.shape[1]):
                colour = _UAV_COLOURS[u % len(_UAV_COLOURS)]
                ax.plot(upaths[:, u, 0], upaths[:, u, 1], color=colour, linewidth=1.6, alpha=0.8)
        uxy = core.uav_xy[i]
        for u in range(uxy.shape[0]):
            colour = _UAV_COLOURS[u % len(_UAV_COLOURS)]
            ax.scatter(
                uxy[u, 0],
                uxy[u, 1],
                marker="^",
                s=110,
                c=colour,
                edgecolors="white",
                linewidths=0.6,
                label="UAV" if u == 0 else None,
            )
        m = core.metrics(i)
        fig.suptitle(
            f"step {m['length']}/{cfg.max_steps}   reward {m['episode_reward']:.1f}   coverage {m['coverage_rate']:.2f}\n"
            f"first searches {m['first_searches']}   searches again {m['searches_again']}   "
            f"collisions {m['collisions']}   false alarms {m['false_alarms']}",
            fontsize=9,
        )
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False, markerscale=0.7)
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
