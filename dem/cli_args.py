"""Arguments shared by the ``dem`` subcommands (``mc``, ``column``): argparse types whose errors
name the allowed range, and the options of a particle family."""
from __future__ import annotations

import argparse


def integer(minimum: int, maximum: int | None = None):
    """An argparse type: an integer in [``minimum``, ``maximum``] (>= ``minimum`` without a maximum;
    the error names the range; argparse names the option)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum or (maximum is not None and value > maximum):
            if maximum is None:
                raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
            raise argparse.ArgumentTypeError(f"must be an integer in [{minimum}, {maximum}], got {text!r}")
        return value

    return parse


SEED = integer(0)
COUNT = integer(1)

#: Monte Carlo samples: the kernels count them in int64 (and 10^12 pairs take days already).
MAX_SAMPLES = 10**12
SAMPLES = integer(1, MAX_SAMPLES)


def add_family(p, polyline: bool) -> None:
    """The options of a particle family (--shape and its parameters); ``polyline``: offer --vertices."""
    from .geometry import ARC_SEGMENTS, ARC_SEGMENTS_RANGE, SHAPES

    g = p.add_argument_group("shape (default: the paper's u)")
    choices = SHAPES if polyline else tuple(s for s in SHAPES if s != "polyline")
    g.add_argument("--shape", choices=choices, default="u",
                   help="u (default); z (arms on opposite sides); bent (arms at --angle to the backbone); "
                        "c (an arc of --arc-segments segments subtending --arc-angle, of the u's rod length "
                        "W (1 + 2 l/w))" + ("; polyline (--vertices)" if polyline else ""))
    g.add_argument("--angle", type=float, default=None,
                   help="bent: angle between each arm and the backbone, degrees in (0, 180); 90 is the u")
    g.add_argument("--arc-angle", type=float, default=None,
                   help="c: the angle the arc subtends at its centre (the opening angle), degrees in (0, 360); "
                        "180 is a half circle")
    g.add_argument("--arc-segments", type=integer(*ARC_SEGMENTS_RANGE), default=None,
                   help=f"c: number of straight segments of the arc, in [{ARC_SEGMENTS_RANGE[0]}, "
                        f"{ARC_SEGMENTS_RANGE[1]}] (default {ARC_SEGMENTS})")
    if polyline:
        g.add_argument("--vertices", default=None,
                       help='polyline: its vertices in units of D, "x,y;x,y;..." (or x,y,z triples in one plane)')


def run_guarded(fn, prog: str) -> int:
    """``fn()``'s exit status, with the ends that ``dem`` and the study scripts share: bad input (any
    DemError) is one line on stderr and exit 2, Ctrl-C exit 130, SIGTERM exit 143 (raised as
    :class:`~dem.errors.Terminated`, so that runs unwind and are recorded as interrupted), and a
    closed output pipe (``| head``) exit 0."""
    import os
    import signal
    import sys
    import threading

    from .errors import DemError, Terminated

    def terminate(signum, frame):
        raise Terminated(f"terminated by signal {signum} (SIGTERM)")

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, terminate)
    try:
        return fn()
    except DemError as exc:  # Terminated is not one
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; finished results are kept, rerun to resume", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{prog}: terminated (SIGTERM); finished results are kept, rerun to resume", file=sys.stderr)
        return 143
    except BrokenPipeError:  # output piped into a reader that stopped early: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
