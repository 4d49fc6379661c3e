"""``python -m dem.mujoco RUN_DIR``: run the MuJoCo collapse written in RUN_DIR (its input.json).

The collapse stage (:class:`dem.mujoco.collapse.MujocoCollapse`) runs this as a subprocess with
the run directory as its working directory.  Bad input: a one-line error, exit status 2.
SIGTERM or Ctrl-C end it with status 143 or 130 and no engine.json (the run is not done; run
again, it resumes from its newest checkpoint).
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from ..errors import InputError


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dem.mujoco",
                                     description="Run the MuJoCo collapse written in RUN_DIR (input.json).")
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a MuJoCo collapse's run directory")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)
    run_dir = Path(args.run_dir)
    try:
        if not run_dir.is_dir():
            raise InputError(f"RUN_DIR must be an existing directory, got {args.run_dir!r}")
        try:
            import mujoco  # noqa: F401
        except ImportError:
            raise InputError("the MuJoCo engine needs the mujoco package: pip install 'dem-entangled[mujoco]'") from None
        from .driver import run_collapse

        run_collapse(run_dir)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
