"""``dem column``: prepare a DEM column and collapse it at several Gamma."""
from __future__ import annotations

import json
import sys
from concurrent.futures import ThreadPoolExecutor

from .cli_args import COUNT, add_family
from .errors import InputError
from .liggghts.checkpoint import CHECKPOINT_SECONDS
from .liggghts.specs import COLLAPSE_SET_KEYS

RESULT_KEYS = ("lw", "gamma", "f", "tau", "tau_ci", "beta", "beta_ci", "floor", "t50", "model", "collapsed",
               "phi_f", "bodies", "lost_bodies", "N_mean_dem", "sim_seconds", "wall_seconds", "run_dir")


def add_parser(sub) -> None:
    from .liggghts.specs import TUBE_REMOVALS

    col = sub.add_parser("column", help="DEM columns with LIGGGHTS: prepare, then collapse at several Gamma")
    cs = col.add_subparsers(dest="column_command", required=True, parser_class=sub._parser_class)
    for name, helptext in (("prepare", "prepare (or reuse) a column for l/w, seed and preset"),
                           ("collapse", "prepare if needed, then collapse the column at each Gamma")):
        p = cs.add_parser(name, help=helptext)
        p.add_argument("--lw", type=float, default=None, help="l/w in 0 or [1e-6, 1.3] (required, except for --shape polyline)")
        add_family(p, polyline=True)
        p.add_argument("--seed", type=int, default=1, help="seed of the pour (default 1)")
        p.add_argument("--preset", default="quick",
                       help="quick (laptop, qualitative), protocol (the quick column, the experiment's 20 s "
                            "preparation) or paper (the experiment's column; cluster)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a column parameter, e.g. youngs=1e8, friction=0.3, t_prep=5; every "
                            "parameter with its unit and allowed range: `dem column params` (or docs/dem.md)")
        p.add_argument("--root", default="runs", help="run store (default ./runs)")
        p.add_argument("--liggghts", default=None, help="LIGGGHTS binary (default $DEM_LIGGGHTS, then PATH)")
        p.add_argument("--templates", default=None, help="folder of templates overriding the shipped ones")
        p.add_argument("--timeout", type=float, default=None, help="wall-clock limit per LIGGGHTS run, s (default none)")
        p.add_argument("--no-progress", action="store_true",
                       help="no progress bar (by default one per LIGGGHTS run, with its ETA, on a terminal)")
        p.add_argument("--engine", default="liggghts", choices=("liggghts", "mujoco"),
                       help="engine of the collapses: liggghts (default) or mujoco (rigid capsule staples with "
                            "static friction, pip install '.[mujoco]'; docs/dem-engines.md); columns are always "
                            "prepared with LIGGGHTS")
        if name == "collapse":
            p.add_argument("--engine-set", action="append", metavar="KEY=VALUE",
                           help="a MuJoCo setting (with --engine mujoco): steps_per_period, timeconst_steps, "
                                "impratio, noslip_iterations, iterations, tolerance, impedance, min_dampratio, "
                                "t_settle, relax_steps")
            p.add_argument("--gamma", required=True, help="comma list of peak accelerations, e.g. 2,3")
            p.add_argument("--t-collapse", type=float, default=None, help="seconds after the ramp (preset default)")
            p.add_argument("--tube-removal", default="instant", choices=TUBE_REMOVALS,
                           help="instant (default), lift (the tube rises at 5 cm/s), or kept (the in-tube "
                                "shaking goes on: a continued preparation)")
            p.add_argument("--contact-windows", default=None, metavar="START:LENGTH,...",
                           help="record every clump-clump contact in these windows (s from the vibration "
                                "start), e.g. 0.5:0.2,3:0.2; see --contact-every")
            p.add_argument("--contact-every", type=int, default=50, help="steps between contact records (default 50)")
            p.add_argument("--collapse-set", action="append", metavar="KEY=VALUE",
                           help="a setting of the collapses only, not of the preparation (the same prepared "
                                f"column): {', '.join(COLLAPSE_SET_KEYS)}; e.g. tangential=no_history, f=15")
            p.add_argument("--jobs", type=COUNT, default=2, help="collapses run side by side (default 2)")
        p.add_argument("--checkpoint-every", type=float, default=CHECKPOINT_SECONDS, metavar="SECONDS",
                       help="simulated seconds between checkpoints (of a collapse's vibration, of a preparation's "
                            "first shaking), from which an interrupted run resumes when run again (default "
                            f"{CHECKPOINT_SECONDS:g}; 0: none)")
    add_fit_parser(cs)
    cs.add_parser("params", help="the column parameters (--set KEY=VALUE): type, unit, allowed range, presets")


def add_fit_parser(cs) -> None:
    p = cs.add_parser("fit", help="refit finished collapse runs (no LIGGGHTS) and rewrite their result.json")
    p.add_argument("run_dirs", nargs="+", help="collapse run directories")


def run_fit(args) -> int:
    from pathlib import Path

    from . import io
    from .liggghts.collapse import read_collapse
    from .liggghts.runner import LiggghtsOutputError

    for d in args.run_dirs:
        d = Path(d)
        if not (d / "timing.json").exists():
            raise InputError(f"{d}: not a collapse run directory (no timing.json)")
        try:
            # the old record as it stands (not RunDir.result(), which refuses one whose h.csv is gone): its
            # wall seconds and software are kept
            old = io.read_json(d / "result.json") if (d / "result.json").exists() else {}
            res = read_collapse(d).to_json()
        except (OSError, ValueError, KeyError, TypeError, LiggghtsOutputError) as exc:  # a damaged or unfinished run
            raise InputError(f"{d}: cannot be refitted ({type(exc).__name__}: {exc})") from None
        res.update({k: old[k] for k in ("wall_seconds", "wall_seconds_total", "software") if k in old})
        io.write_json(d / "result.json", res)
        print(json.dumps({k: res.get(k) for k in RESULT_KEYS}))
    return 0


def parse_contact_windows(text: str | None, every: int) -> dict | None:
    """``--contact-windows 0.5:0.2,3:0.2`` as ``{"windows": [[0.5, 0.2], [3, 0.2]], "every": N}``."""
    if not text:
        return None
    windows = []
    for item in text.split(","):
        try:
            start, length = (float(v) for v in item.split(":"))
        except ValueError:
            raise InputError(f"contact-windows must be START:LENGTH pairs in s separated by commas, "
                             f"got {item!r}") from None
        windows.append([start, length])
    return {"windows": windows, "every": every}


def _lw_and_shape(args) -> tuple[float, dict]:
    """``(lw, shape)`` of the column commands' --lw and --shape options (a polyline has l/w 0)."""
    from .geometry import family_lw, shape_spec

    return family_lw(args.shape, args.lw), shape_spec(args.shape, args.angle, args.arc_angle, args.arc_segments,
                                                      args.vertices)


def waiting_note(running: dict) -> None:
    """Told when another process holds the run (a campaign, another command): we wait for it."""
    who = f"pid {running.get('pid')} on {running.get('host')}" if running else "another process"
    print(f"waiting for {who}, which runs this directory; its result will be used", file=sys.stderr, flush=True)


def run(args) -> int:
    if args.column_command == "fit":
        return run_fit(args)
    from .liggghts.params import parse_overrides
    from .liggghts.specs import column_spec, parameter_table

    if args.column_command == "params":
        print(parameter_table(), end="")
        return 0
    from .liggghts.collapse import collapse
    from .liggghts.preparation import prepare
    from .liggghts.deck import templates_digest

    # every input is checked before anything is written
    lw, shape = _lw_and_shape(args)
    spec = column_spec(lw, args.seed, args.preset, shape=shape, **parse_overrides(args.set))
    templates_digest(args.templates)
    progress = not args.no_progress
    from .liggghts.resume import check_checkpoint_every

    check_checkpoint_every(args.checkpoint_every)
    if args.engine == "mujoco" and args.column_command == "prepare":
        raise InputError("engine = mujoco: the MuJoCo engine collapses LIGGGHTS-prepared columns; prepare with "
                         "--engine liggghts (the default), then `dem column collapse --engine mujoco`")
    if args.column_command == "prepare":
        res = prepare(spec, args.root, args.liggghts, args.templates, args.timeout, progress=progress,
                      on_wait=waiting_note, checkpoint_every=args.checkpoint_every)
        rec = res.to_json()
        print(json.dumps({k: rec[k] for k in ("lw", "seed", "bodies", "lost_bodies", "phi_f", "column_height",
                                               "N_mean_dem", "wall_seconds", "run_dir")}))
        return 0
    try:
        gammas = [float(g) for g in args.gamma.split(",") if g.strip()]
    except ValueError:
        raise InputError(f"gamma must be a comma list of numbers, got {args.gamma!r}") from None
    from .liggghts.specs import check_gamma

    if not gammas:
        raise InputError(f"gamma must be a comma list of numbers, got {args.gamma!r}")
    gammas = list(dict.fromkeys(gammas))  # a Gamma given twice is one run
    for g in gammas:
        check_gamma(g)
    from .liggghts.collapse import check_contact_windows
    from .liggghts.params import PARAM
    from .liggghts.specs import check_collapse_set, with_collapse_set

    t_record = spec.t_collapse if args.t_collapse is None else PARAM["t_collapse"].parse(args.t_collapse)
    contacts = parse_contact_windows(args.contact_windows, args.contact_every)
    collapse_set = check_collapse_set(args.collapse_set)  # --collapse-set KEY=VALUE
    check_contact_windows(with_collapse_set(spec, collapse_set), contacts, t_record)  # checked before the preparation
    options = mujoco_options(args, spec, collapse_set, contacts)
    prep = prepare(spec, args.root, args.liggghts, args.templates, args.timeout, progress=progress,
                   on_wait=waiting_note, checkpoint_every=args.checkpoint_every)
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:  # the work is in LIGGGHTS subprocesses
        # one bar per collapse running side by side, each on its own line
        if options is None:
            futures = [pool.submit(collapse, prep.run_dir, spec, g, args.t_collapse, 10, args.tube_removal,
                                   args.liggghts, args.templates, args.timeout, contacts,
                                   progress=progress and {"position": k % args.jobs}, collapse_set=collapse_set,
                                   on_wait=waiting_note, checkpoint_every=args.checkpoint_every)
                       for k, g in enumerate(gammas)]
        else:
            from .mujoco.collapse import mujoco_collapse

            futures = [pool.submit(mujoco_collapse, prep.run_dir, spec, g, args.t_collapse, collapse_set,
                                   options.settings, options.t_settle, options.relax_steps, args.timeout,
                                   on_wait=waiting_note, checkpoint_every=args.checkpoint_every)
                       for g in gammas]
        try:
            results = [fut.result() for fut in futures]
        except BaseException as exc:
            if not isinstance(exc, Exception):  # Ctrl-C, SIGTERM: end the other threads' runs, then stop
                from .liggghts.runner import stop_all

                stop_all(exc)
            raise
    for res in results:
        rec = res.to_json()
        print(json.dumps({k: rec.get(k) for k in RESULT_KEYS}))
    from pathlib import Path

    from postprocess.figures import collapse_figure, render_columns

    prep_dir = Path(prep.run_dir)
    png = collapse_figure(sorted(p.parent for p in prep_dir.glob("collapse-*/result.json")),
                          prep_dir / "collapse.png", title=f"l/w = {spec.lw:g}, {spec.preset} preset",
                          note=collapse_note(spec))
    print(f"h(t) with fits: {png}")
    # the prepared column and each pile, from one fixed side camera
    renders = [(prep_dir / "column.vtu", prep_dir / "column_before.png", f"l/w = {spec.lw:g}, prepared")]
    for res in results:
        d = Path(res.run_dir)
        last = max(d.glob("frames/f_*.vtu"), key=lambda f: int(f.stem.split("_")[-1]), default=None)
        if last is not None:
            renders.append((last, d / "column_after.png", f"l/w = {spec.lw:g}, Gamma = {res.gamma:g}, end"))
    render_columns(renders, w=spec.w, plate_half_width=spec.plate_half_width)
    print(f"renders: {prep_dir}/column_before.png, collapse-*/column_after.png")
    return 0


def mujoco_options(args, spec, collapse_set: dict, contacts):
    """The MuJoCo collapses' options (``--engine mujoco``, ``--engine-set``), checked against the
    column before anything is prepared; None for LIGGGHTS collapses (which take no ``--engine-set``)."""
    if args.engine != "mujoco":
        if args.engine_set:
            raise InputError("engine-set: MuJoCo settings need --engine mujoco")
        return None
    from .mujoco.collapse import MujocoOptions, check_mujoco_collapse

    if contacts:
        raise InputError("contact-windows: a LIGGGHTS collapse's contact dumps; the MuJoCo engine records its "
                         "contacts' friction share itself")
    options = MujocoOptions.from_pairs(args.engine_set)
    check_mujoco_collapse(spec, collapse_set, options, args.tube_removal)
    return options


def collapse_note(spec) -> str:
    """The line under a column's collapse figure: its preparation and record, and where the protocol's
    results are (a short preparation compresses the curves: quick's beta ~ 1.3-2, not the paper's)."""
    note = (f"{spec.preset} preset: {spec.t_prep:g} s of preparation at Gamma = {spec.gamma_prep:g}, "
            f"{spec.t_collapse:g} s records, phase-sampled h.")
    if spec.t_prep < 20.0:
        note += (" The experiment's 20 s preparation (the protocol preset) changes tau, beta and the floor: "
                 "docs/dem-validity.md.")
    return note
