"""The RL Zoo's plotting scripts, run as they are, that write their figures as image files without a display.

    python -m sb3_mets.plots all_plots -a ets_mappo mappo -e METS-v1 -f trained_agents -min 5700000 -max 6000000 \\
        -print --save curves.png
    python -m sb3_mets.plots plot_train -a ets_mappo -e METS-v1 -f trained_agents -w 200 --save train.png

TOOL is one of ``rl_zoo3.plots``' scripts (all_plots, plot_train, plot_from_file); every flag but ``--save`` is
the script's own (``python -m sb3_mets.plots TOOL -h`` lists them) and the script's own function runs on them.
With ``--save FILE`` the script runs on matplotlib's Agg backend (no window, no display needed) and each figure
it draws is written: FILE for a single figure, else ``FILE-stem_LABEL.suffix`` per figure (LABEL: the figure's
window title), each path printed. Without ``--save`` the figures are shown as the Zoo shows them; where
matplotlib has no display (a non-interactive backend such as Agg) one line says that nothing was shown.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

__all__ = ["TOOLS", "build_parser", "main", "save_figures", "zoo_function"]

#: the Zoo's plotting scripts: TOOL -> (module, function)
TOOLS = {
    "all_plots": ("rl_zoo3.plots.all_plots", "all_plots"),
    "plot_train": ("rl_zoo3.plots.plot_train", "plot_train"),
    "plot_from_file": ("rl_zoo3.plots.plot_from_file", "plot_from_file"),
}
#: matplotlib's built-in backends that draw no window
NON_INTERACTIVE = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def build_parser() -> argparse.ArgumentParser:
    """The wrapper's own arguments; the rest of the command line is the Zoo script's."""
    parser = argparse.ArgumentParser(
        prog="python -m sb3_mets.plots",
        usage="python -m sb3_mets.plots TOOL [the Zoo script's flags] [--save FILE]",
        description=__doc__.split("\n")[0],
        epilog="python -m sb3_mets.plots TOOL -h: the Zoo script's flags.",
        add_help=False,
        allow_abbrev=False,
    )
    parser.add_argument("tool", choices=sorted(TOOLS), help="the rl_zoo3.plots script to run")
    parser.add_argument("--save", metavar="FILE", help="write each figure as an image file (format from the suffix)")
    return parser


def zoo_function(tool: str):
    """The Zoo script's function (``TOOLS[tool]``)."""
    module, function = TOOLS[tool]
    return getattr(importlib.import_module(module), function)


def _shows_windows() -> bool:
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    args, zoo_argv = parser.parse_known_args(argv)
    if args.save is not None:
        import matplotlib

        matplotlib.use("Agg", force=True)  # no window: the figures go to files
    try:
        function = zoo_function(args.tool)
    except ImportError as err:
        print(f"error: {err.name} is missing; install the plots extra: pip install 'sb3_mets[plots]'.", file=sys.stderr)
        return 2
    from matplotlib import pyplot as plt

    plt.close("all")  # the figures written or shown are the script's
    argv0, show = sys.argv, plt.show
    sys.argv = [f"rl_zoo3.plots.{args.tool}", *zoo_argv]
    if args.save is not None:
        plt.show = lambda *a, **k: None  # the scripts' plt.show(): the figures stay open to be saved
    try:
        function()
    finally:
        sys.argv, plt.show = argv0, show
    if args.save is not None:
        written = save_figures(args.save)
        for name in written:
            print(f"wrote {name}")
        if not written:
            print(f"sb3_mets.plots: {args.tool} drew no figure; nothing written", file=sys.stderr)
            return 1
    elif not _shows_windows() and "--no-display" not in zoo_argv:
        print(
            f"sb3_mets.plots: matplotlib's backend is {plt.get_backend().lower()} (no display): nothing shown; "
            "--save FILE.png writes the figures",
            file=sys.stderr,
        )
        plt.close("all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
