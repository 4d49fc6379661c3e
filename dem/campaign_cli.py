"""``dem campaign``: run and inspect campaigns (see dem.campaign)."""
from __future__ import annotations

import os

from .errors import InputError


def add_parser(sub) -> None:
    camp = sub.add_parser("campaign", help="sweeps of l/w x Gamma x replicas on Dask, resumable")
    cs = camp.add_subparsers(dest="campaign_command", required=True, parser_class=sub._parser_class)
    for name, helptext in (("run", "run (or resume) every run of the campaign"),
                           ("status", "table of runs: done, failed (with the reason), running, pending"),
                           ("report", "tidy tables (Parquet, CSV), Delta per shape, figures and index.md")):
        p = cs.add_parser(name, help=helptext)
        p.add_argument("spec", help="campaign spec (TOML)")
        p.add_argument("--root", default=None, help="run store (default runs/<name>)")
        if name == "run":
            p.add_argument("--scheduler", default=None, help="address of an existing dask.distributed scheduler")
            p.add_argument("--workers", type=int, default=None,
                           help="local worker processes, one LIGGGHTS run each (default: one per core)")
            p.add_argument("--no-progress", action="store_true", help="no progress bar")
        if name == "report":
            p.add_argument("--mc", default="docs/mc/paper-default/table.csv",
                           help="Monte Carlo sweep table.csv to compare with (default: the committed sweep)")


def run(args) -> int:
    from .campaign import CampaignSpec, campaign_status, format_status, run_campaign

    spec = CampaignSpec.from_toml(args.spec)
    root = args.root or os.path.join("runs", spec.name)
    if args.campaign_command == "status":
        print(format_status(campaign_status(spec, root)))
        return 0
    if args.campaign_command == "report":
        from .campaign import write_report

        rep = write_report(spec, root, args.mc)
        print(f"report: {rep / 'index.md'}")
        return 0
    from distributed import Client, LocalCluster

    if args.scheduler:
        client = Client(args.scheduler)
        cluster = None
    else:
        n = args.workers or os.cpu_count() or 1
        if n < 1:
            raise InputError(f"workers must be >= 1, got {n}")
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        records = run_campaign(spec, root, client, progress=not args.no_progress)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    failed = [r for r in records if r["status"] == "failed"]
    print(format_status(campaign_status(spec, root)))
    return 1 if failed else 0
