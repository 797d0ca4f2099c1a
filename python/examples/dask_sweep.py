"""Runs a sweep's shards on a Dask distributed.LocalCluster, merges them,
and shows that the merged result is `armctl sweep`'s runs.csv.

    python python/examples/dask_sweep.py scenarios/sweeps/control-period.toml \
        --shards 4 --workers 2 [--cli target/release/armctl]

Each Dask task runs one shard, `armctl.sweep(path, shard=(k, n), threads=1)`
(shard k of n holds the runs index % n == k - 1, as `--shard k/n`); the
merge puts the rows back in index order. The same code runs on any Dask
cluster (replace the LocalCluster by your scheduler's address), as long as
the workers can read the sweep file and its base scenario.

Compared with `armctl.sweep(path)` in this process, and with the CLI's
runs.csv when --cli names the armctl binary. Exits 1 if anything differs.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Dict, List

import numpy as np

import armctl


def run_shard(path: str, k: int, n: int) -> Dict[str, np.ndarray]:
    """One shard, on a Dask worker (one thread: the cluster runs the shards in parallel)."""
    return armctl.sweep(path, threads=1, shard=(k, n))


def merge(parts: List[Dict[str, np.ndarray]]) -> Dict[str, np.ndarray]:
    """The shards' columns joined, rows in index order (what `armctl merge` does to runs.csv)."""
    names = list(parts[0])
    joined = {name: np.concatenate([p[name] for p in parts]) for name in names}
    order = np.argsort(joined["index"], kind="stable")
    return {name: column[order] for name, column in joined.items()}


def sweep_on_dask(path: str, shards: int, workers: int) -> Dict[str, np.ndarray]:
    """The whole sweep, its shards run as Dask tasks on a local cluster."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            futures = [client.submit(run_shard, path, k, shards, pure=False) for k in range(1, shards + 1)]
            return merge(client.gather(futures))


def differences(a: Dict[str, np.ndarray], b: Dict[str, np.ndarray]) -> List[str]:
    """The columns where two sweeps' results differ (NaN equal to NaN)."""
    if list(a) != list(b):
        return [f"columns {list(a)} != {list(b)}"]
    out = []
    for name in a:
        x, y = a[name], b[name]
        if x.dtype == object or y.dtype == object:
            same = len(x) == len(y) and all(str(p) == str(q) for p, q in zip(x, y))
        else:
            same = x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
        if not same:
            out.append(name)
    return out


def cli_columns(cli: str, path: str) -> Dict[str, np.ndarray]:
    """`armctl sweep`'s runs.csv, as columns typed as armctl.sweep types them."""
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([cli, "sweep", path, "--out", out], check=True, capture_output=True)
        with open(Path(out) / "runs.csv", newline="") as f:
            rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    columns: Dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        cells = [r[i] for r in body]
        if name == "index":
            columns[name] = np.array([int(c) for c in cells], dtype=np.int64)
        elif name in ("status", "reason"):
            columns[name] = np.array(cells, dtype=object)
        else:
            columns[name] = np.array([float(c) for c in cells], dtype=np.float64)
    return columns


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", help="a sweep file (TOML)")
    parser.add_argument("--shards", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cli", help="the armctl binary, to compare with its runs.csv too")
    args = parser.parse_args()
    merged = sweep_on_dask(args.sweep, args.shards, args.workers)
    print(f"{len(merged['index'])} runs in {args.shards} shards on {args.workers} Dask workers")
    failed = False
    for label, other in [("armctl.sweep", armctl.sweep(args.sweep))] + (
        [("the CLI's runs.csv", cli_columns(args.cli, args.sweep))] if args.cli else []
    ):
        diff = differences(merged, other)
        print(f"merged == {label}: {not diff}" + (f" (differs in {', '.join(diff)})" if diff else ""))
        failed |= bool(diff)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
