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
import sys

from sb3_mets.runs.zoo_plots import TOOLS, run_zoo_plot, save_figures, shows_windows, zoo_function

__all__ = ["TOOLS", "build_parser", "main", "save_figures", "zoo_function"]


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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    args, zoo_argv = parser.parse_known_args(argv)
    try:
        written = run_zoo_plot(args.tool, zoo_argv, args.save)
    except ImportError as err:
        print(f"error: {err.name} is missing; install the plots extra: pip install 'sb3_mets[plots]'.", file=sys.stderr)
        return 2
    for name in written:
        print(f"wrote {name}")
    if args.save is not None and not written:
        print(f"sb3_mets.plots: {args.tool} drew no figure; nothing written", file=sys.stderr)
        return 1
    if args.save is None and not shows_windows() and "--no-display" not in zoo_argv:
        from matplotlib import pyplot as plt

        print(
            f"sb3_mets.plots: matplotlib's backend is {plt.get_backend().lower()} (no display): nothing shown; "
            "--save FILE.png writes the figures",
            file=sys.stderr,
        )
        plt.close("all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
