"""Campaign performance figures (printed, not asserted).

    python benchmarks/bench_campaign.py
    python benchmarks/bench_campaign.py --quick   # one shape, one replica, a 1,000-run status (checks the script)

1. Throughput of the same small campaign with 1 and with 2 local workers.
2. Scheduling overhead per run: store look-up, rendering and submission of
   runs that are already done (so nothing but the machinery is timed).
3. ``campaign status`` on a synthetic store of 10,000 runs.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

SPEC = """
name = "{name}"
shapes = {shapes}
gammas = [2.0, 3.0]
replicas = {replicas}
seed = 21
t_collapse = 0.2
[overrides]
t_prep = 0.1
t_settle = 0.02
t_rest = 0.0333
ramp_periods = 2
column_height = 0.006
tube_diameter = 0.018
plate_half_width = 0.04
"""


def main(argv=None) -> None:
    import argparse

    from distributed import Client, LocalCluster

    from dem import io
    from dem.campaign.driver import campaign_status, run_campaign
    from dem.campaign.spec import CampaignSpec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small runs: checks the script, not figures")
    args = ap.parse_args(argv)
    shapes, replicas = ("[0.3]", 1) if args.quick else ("[0.3, 0.45, 0.6]", 2)

    base = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    rates = {}
    for workers in (1, 2):
        path = base / f"w{workers}.toml"
        path.write_text(SPEC.format(name=f"w{workers}", shapes=shapes, replicas=replicas))
        spec = CampaignSpec.from_toml(path)
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                          host="127.0.0.1") as cluster, Client(cluster) as client:
            t0 = time.perf_counter()
            recs = run_campaign(spec, base / f"runs{workers}", client, progress=False)
            wall = time.perf_counter() - t0
            assert all(r["status"] == "done" for r in recs)
            # overhead: the same campaign again, every run already done
            t1 = time.perf_counter()
            again = run_campaign(spec, base / f"runs{workers}", client, progress=False)
            over = (time.perf_counter() - t1) / len(again)
        rates[workers] = len(recs) / wall
        print(f"{workers} worker(s): {len(recs)} runs in {wall:.1f} s = {rates[workers] * 60:.1f} runs/min; "
              f"overhead per finished run (look-up, submission, result) {over * 1e3:.0f} ms")
    print(f"throughput 2 workers / 1 worker: {rates[2] / rates[1]:.2f}x (goal >= 1.7x)")

    # status on 10,000 runs: 100 shapes x 10 replicas x 9 Gamma + their 1,000 preparations (quick: 1,000 runs)
    spec_path = base / "big.toml"
    stop = 0.1 if args.quick else 1.0
    spec_path.write_text(f'name = "big"\nshapes = {{start = 0.01, stop = {stop}, step = 0.01}}\n'
                         'gammas = [1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.4, 2.6, 2.8]\nreplicas = 10\n')
    spec = CampaignSpec.from_toml(spec_path)
    root = base / "big"
    rows = campaign_status(spec, root)
    for k, row in enumerate(rows):  # a store with every state
        d = Path(row["run_dir"])
        d.mkdir(parents=True, exist_ok=True)
        if k % 10 == 0:
            io.write_json(d / "failed.json", {"error": "synthetic failure"})
        elif k % 10 == 1:
            io.write_json(d / "running.json", {"host": "elsewhere", "pid": 1})
        elif k % 10 != 2:
            io.write_json(d / "result.json", {"synthetic": True})
    t0 = time.perf_counter()
    rows = campaign_status(spec, root)
    dt = time.perf_counter() - t0
    counts = {s: sum(r["state"] == s for r in rows) for s in ("done", "failed", "running", "pending")}
    print(f"status on {len(rows)} runs: {dt:.2f} s (goal <= 2 s); {counts}")


if __name__ == "__main__":
    main()
