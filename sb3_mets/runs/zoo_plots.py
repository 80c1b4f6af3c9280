"""The RL Zoo's plotting scripts (``rl_zoo3.plots``) run as they are, their figures written as image files."""

from __future__ import annotations

import importlib
import os
import re
import sys

__all__ = ["TOOLS", "NON_INTERACTIVE", "zoo_function", "shows_windows", "save_figures", "run_zoo_plot"]

#: the Zoo's plotting scripts: TOOL -> (module, function)
TOOLS = {
    "all_plots": ("rl_zoo3.plots.all_plots", "all_plots"),
    "plot_train": ("rl_zoo3.plots.plot_train", "plot_train"),
    "plot_from_file": ("rl_zoo3.plots.plot_from_file", "plot_from_file"),
}
#: matplotlib's built-in backends that draw no window
NON_INTERACTIVE = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def zoo_function(tool: str):
    """The Zoo script's function (``TOOLS[tool]``)."""
    module, function = TOOLS[tool]
    return getattr(importlib.import_module(module), function)


def shows_windows() -> bool:
    import matplotlib

    return matplotlib.get_backend().lower() not in NON_INTERACTIVE


def save_figures(path: str) -> list[str]:
    """Write every open figure (``path`` for a single one, else one file per figure named by its label) and close
    them; the paths written."""
    from matplotlib import pyplot as plt

    numbers = plt.get_fignums()
    stem, suffix = os.path.splitext(path)
    written: list[str] = []
    for number in numbers:
        figure = plt.figure(number)
        if len(numbers) == 1:
            name = path
        else:
            label = re.sub(r"[^\w.-]+", "_", figure.get_label()).strip("_") or str(number)
            name = f"{stem}_{label}{suffix}"
            if name in written:
                name = f"{stem}_{label}_{number}{suffix}"
        figure.savefig(name, bbox_inches="tight")
        written.append(name)
    plt.close("all")
    return written


def run_zoo_plot(tool: str, zoo_argv: list[str], save: str | None) -> list[str]:
    """Run the Zoo script ``tool`` on its own flags ``zoo_argv`` (as ``sys.argv``); with ``save``, on matplotlib's
    Agg backend with its ``plt.show()`` a no-op, then every figure it drew written (:func:`save_figures`). Returns
    the paths written ([] without ``save``). An ImportError names a missing module of the plots extra."""
    if save is not None:
        import matplotlib

        matplotlib.use("Agg", force=True)  # no window: the figures go to files
    function = zoo_function(tool)
    from matplotlib import pyplot as plt

    plt.close("all")  # the figures written or shown are the script's
    argv0, show = sys.argv, plt.show
    sys.argv = [f"rl_zoo3.plots.{tool}", *zoo_argv]
    if save is not None:
        plt.show = lambda *a, **k: None  # the scripts' plt.show(): the figures stay open to be saved
    try:
        function()
    finally:
        sys.argv, plt.show = argv0, show
    return save_figures(save) if save is not None else []
