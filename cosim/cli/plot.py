"""``mr-cosim plot``: the command over `cosim.figures.signals` (what it reads, how it draws,
and its Python API: ``from cosim import plot``). One reason to change: the command's
arguments and messages.
"""
from __future__ import annotations

from pathlib import Path

from cosim.errors import UsageError
from cosim.figures import style as figures
from cosim.figures.signals import default_out, out_format, plot, read_result


# -------------------------------------------------------------------------------- CLI
def split_arguments(args) -> tuple:
    """``(results, signals)`` of the command's positional arguments: the first is a RESULT,
    and so is each following one that is an existing file or folder; from the first that is
    not, all are SIGNALs."""
    args = list(args)
    if not args:
        raise UsageError("give a RESULT: a run folder or a CSV file")
    n = 1
    while n < len(args) and Path(args[n]).exists():
        n += 1
    return args[:n], args[n:]


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="draw the signals of a run (or several overlaid), one per panel",
        usage="mr-cosim plot [-h] [--from T0] [--to T1] [--out FILE] [--dpi N] "
              "[--fmu FILE ...] RESULT [RESULT ...] [SIGNAL ...]",
        description="Draw recorded signals, one per panel on a shared time axis. A RESULT is "
                    "a run folder (timeseries.csv + summary.json: the descriptions and units "
                    "of the run's FMUs on the panels, scenario, seed, road and step in the "
                    "title) or an FMI cross-check CSV (first column time; --fmu gives its "
                    "descriptions and units). The first argument is a RESULT; each following "
                    "one that is an existing file or folder is another RESULT, overlaid in its "
                    "own style; the rest are SIGNAL names. No SIGNAL: the body's heave, pitch "
                    "and roll accelerations and angles, else the first four columns. Options "
                    "go before or after the RESULTs and SIGNALs, not between them.",
        epilog="examples: mr-cosim plot runs/combined; mr-cosim plot runs/passive "
               "runs/combined vehicle.a_g vehicle.defl_FR --from 2 --to 4 --out cmp.svg")
    p.add_argument("arguments", nargs="+", metavar="RESULT|SIGNAL",
                   help="RESULTs first (existing paths), then SIGNALs (column names)")
    p.add_argument("--from", dest="start", type=float, metavar="T0",
                   help="start of the time window [s] (default: the first sample)")
    p.add_argument("--to", dest="stop", type=float, metavar="T1",
                   help="end of the time window [s] (default: the last sample)")
    p.add_argument("--out", metavar="FILE",
                   help="the figure; .png, .svg or .pdf (default: RESULT/plot.png, "
                        "RESULT/plot_vs_OTHER.png for an overlay, NAME.plot.png beside a CSV)")
    p.add_argument("--dpi", type=float, default=figures.DPI,
                   help=f"resolution of a PNG [dots per inch] (default {figures.DPI}, "
                        f"{figures.DPI_RANGE[0]} to {figures.DPI_RANGE[1]})")
    p.add_argument("--fmu", action="append", default=[], metavar="FILE",
                   help="an FMU whose model description gives the units and descriptions "
                        "of a CSV's signals (repeatable; a run folder's own FMUs are read "
                        "from its summary.json)")
    p.set_defaults(func=_cmd_plot)


def _cmd_plot(args) -> int:
    sources, signals = split_arguments(args.arguments)
    figures.check_dpi(args.dpi)
    if args.out is not None:
        out_format(args.out)  # before anything is read
    for fmu in args.fmu:
        if not Path(fmu).is_file():
            raise UsageError(f"--fmu {fmu}: no such FMU file")
    results = [read_result(s) for s in sources]
    out = Path(args.out) if args.out is not None else default_out(results)
    path = plot(results, signals or None, args.start, args.stop, out, args.dpi,
                fmus=args.fmu)
    print(f"wrote {path}")
    return 0
