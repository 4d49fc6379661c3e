"""``dem campaign``: run and inspect campaigns (see dem.campaign)."""
from __future__ import annotations

import argparse
import logging
import os
import re
import sys
from pathlib import Path

from .errors import InputError

#: What a SLURM partition name and a time limit may be: they are written into a job script, so
#: nothing else (a newline, a quote, a ';') may reach it.
PARTITION = re.compile(r"[A-Za-z0-9_.,-]{1,100}")
TIME = re.compile(r"(\d{1,3}-)?\d{1,4}(:\d{2}){0,2}")


def slurm_word(option: str, pattern):
    def parse(text: str) -> str:
        if not pattern.fullmatch(text):
            raise argparse.ArgumentTypeError(f"must match {pattern.pattern}, got {text!r}")
        return text
    parse.__name__ = option
    return parse


def add_parser(sub) -> None:
    camp = sub.add_parser("campaign", help="sweeps of l/w x Gamma x replicas on Dask, resumable")
    cs = camp.add_subparsers(dest="campaign_command", required=True, parser_class=sub._parser_class)
    cmp_ = cs.add_parser("compare", help="a factor study: campaigns side by side (tables, figures, index.md)")
    cmp_.add_argument("specs", nargs="+", help="campaign specs (TOML), each with its own store or runs/<name>")
    cmp_.add_argument("--out", required=True, help="output directory")
    cmp_.add_argument("--root", default=None, help="one run store that holds every campaign's runs (default: each "
                                                   "spec's store, else runs/<name>)")
    pack = cs.add_parser("pack", help="pack a store's runs of some campaigns for another machine (no frames, "
                                      "two newest checkpoints of unfinished runs)")
    pack.add_argument("specs", nargs="+", help="campaign specs (TOML) whose runs are packed")
    pack.add_argument("--root", required=True, help="the run store")
    pack.add_argument("--out", required=True, help="archive to write (.tar.gz)")
    pack.add_argument("--frames", action="store_true", help="also the frame series (frames/, prep_frames/)")
    unpack = cs.add_parser("unpack", help="unpack a packed store into a store (existing runs are kept)")
    unpack.add_argument("archive", help="a packed store (dem campaign pack)")
    unpack.add_argument("--root", required=True, help="the run store to unpack into")
    for name, helptext in (("run", "run (or resume) every run of the campaign"),
                           ("status", "table of runs: done, failed (with the reason), running, pending"),
                           ("report", "tidy tables (Parquet, CSV), Delta per shape, figures and index.md"),
                           ("sbatch", "write a SLURM submission script (job arrays: preparations, then collapses)"),
                           ("task", "run one task of the campaign by index (what a SLURM array element does)")):
        p = cs.add_parser(name, help=helptext)
        p.add_argument("spec", help="campaign spec (TOML)")
        p.add_argument("--root", default=None, help="run store (default: the spec's store, else runs/<name>)")
        if name == "run":
            p.add_argument("--scheduler", default=None, help="address of an existing dask.distributed scheduler")
            p.add_argument("--workers", type=int, default=None,
                           help="local worker processes, one LIGGGHTS run each (default: one per core)")
            p.add_argument("--no-progress", action="store_true", help="no progress bar")
        if name == "sbatch":
            p.add_argument("--out", default=None, help="script path (default ROOT/submit.sh)")
            p.add_argument("--partition", default=None, type=slurm_word("--partition", PARTITION),
                           help="SLURM partition (letters, digits, '_', '-', '.', ',')")
            p.add_argument("--time", default="24:00:00", type=slurm_word("--time", TIME),
                           help="time limit per run, [D-]HH:MM:SS, MM or MM:SS (default 24:00:00)")
        if name == "task":
            p.add_argument("--index", type=int, required=True, help="task index (preparations first)")
        if name == "report":
            p.add_argument("--mc", default=None,
                           help="Monte Carlo sweep table.csv to compare with (default: the committed sweep, "
                                "docs/mc/paper-default/table.csv, when present)")


def run(args) -> int:
    from .campaign import CampaignSpec, campaign_status, format_status, run_campaign

    most = 4 * (os.cpu_count() or 1)
    if getattr(args, "workers", None) is not None and not 1 <= args.workers <= most:
        raise InputError(f"workers must be an integer in [1, {most}] (4 per core), got {args.workers}")
    if getattr(args, "scheduler", None) is not None and not args.scheduler.strip():
        raise InputError("--scheduler must be an address such as tcp://HOST:8786, got an empty string")
    if args.campaign_command == "compare":
        from .campaign import compare_campaigns

        specs = [CampaignSpec.from_toml(p) for p in args.specs]
        out = compare_campaigns(specs, args.out, roots=[args.root] * len(specs) if args.root else None)
        print(f"study: {out / 'index.md'}")
        return 0
    if args.campaign_command in ("pack", "unpack"):
        from .campaign.transfer import pack_store, unpack_store

        if args.campaign_command == "pack":
            done = pack_store([CampaignSpec.from_toml(p) for p in args.specs], args.root, args.out, args.frames)
            print(f"{done.archive}: {done.finished} finished and {done.unfinished} unfinished runs, "
                  f"{done.bytes / 1e6:.1f} MB")
        else:
            done = unpack_store(args.archive, args.root)
            print(f"{args.root}: {len(done.added)} runs added, {len(done.kept)} already there (kept)")
        return 0
    spec = CampaignSpec.from_toml(args.spec)
    root = spec.root(args.root)
    if args.campaign_command == "status":
        print(format_status(campaign_status(spec, root)))
        return 0
    if args.campaign_command == "sbatch":
        from . import io
        from .campaign import sbatch_script, task_list

        out = args.out or os.path.join(root, "submit.sh")
        if os.path.isdir(out):
            raise InputError(f"--out must be a file name for the script, got the directory {out}")
        io.ensure_writable_dir(os.path.dirname(os.path.abspath(out)), option="--out")
        io.write_text(out, sbatch_script(spec, args.spec, root, args.partition, args.time))
        os.chmod(out, 0o755)
        print(f"{out}: {len(task_list(spec))} runs; submit with: bash {out}")
        return 0
    if args.campaign_command == "task":
        import json as _json

        from . import io
        from .campaign import run_task, task_run

        task_run(spec, args.index)  # a bad index is refused before the store is made
        io.ensure_writable_dir(root, option="--root")  # a bad store is bad input, not a failed run
        rec = run_task(spec, root, args.index)
        print(_json.dumps(rec))
        return 0 if rec["status"] == "done" else 1
    if args.campaign_command == "report":
        from .campaign import write_report

        mc = args.mc
        if mc is None:  # the sweep committed with the sources, if they are here
            committed = Path(__file__).resolve().parent.parent / "docs" / "mc" / "paper-default" / "table.csv"
            mc = committed if committed.is_file() else None
        rep = write_report(spec, root, mc)
        print(f"report: {rep / 'index.md'}")
        return 0
    from . import io

    io.ensure_writable_dir(root, option="campaign directory")  # before any worker starts
    from distributed import Client, LocalCluster

    if args.scheduler:
        try:
            client = Client(args.scheduler, timeout=30)
        except (OSError, ValueError, TypeError) as exc:  # unreachable, or not a scheduler address
            raise InputError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
        cluster = None
    else:
        import dask

        n = args.workers or os.cpu_count() or 1
        # a worker that dies under a run (out of memory, killed) is not retried three times over
        # hours of LIGGGHTS: once, then the run is a failed record and the campaign goes on
        dask.config.set({"distributed.scheduler.allowed-failures": 1})
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        records = run_campaign(spec, root, client, progress=not args.no_progress)
    except BaseException:  # Ctrl-C or SIGTERM: the campaign's runs are recorded; the cluster's shutdown is noise
        quiet_shutdown(client)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    failed = [r for r in records if r["status"] == "failed"]
    print(format_status(campaign_status(spec, root)))
    for r in failed:  # also those that could not be recorded in a run directory
        print(f"failed: {r.get('run_dir') or 'a run'}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


SILENCE_TIMEOUT = 5.0  # s to wait for the workers to silence their loggers before the cluster closes


def silence_distributed() -> None:
    """Raise every ``distributed`` logger of this process to CRITICAL (an interrupted cluster's shutdown
    logs heartbeat failures and killed worker processes: noise, since every run is already recorded)."""
    names = [n for n in list(logging.root.manager.loggerDict) if n == "distributed" or n.startswith("distributed.")]
    for name in names or ["distributed"]:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def quiet_shutdown(client) -> None:
    """Silence distributed's shutdown noise in this process and, when they still answer, in the workers,
    before the client and the cluster close (in that order, in the caller's ``finally``)."""
    import threading

    silence_distributed()

    def tell_workers():
        try:
            client.run(silence_distributed)
        except BaseException:  # workers already gone: close anyway
            pass

    asking = threading.Thread(target=tell_workers, daemon=True)
    asking.start()
    asking.join(SILENCE_TIMEOUT)  # a loaded machine must not hold the interrupt up
