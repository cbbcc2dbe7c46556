"""Sweep throughput: runs per second of the Fig. 6 scenario (PFVS, 6 s at 1 ms, the
paper's 3 N push) serially, on a 2-process pool, and on a Dask LocalCluster of two
worker processes on 127.0.0.1; and the Dask path's overhead against the pool.

    python benchmarks/bench_sweep.py [--runs 12] [--repeats 3]

Prints medians over the repeats. Pool and Dask times include handing out the runs and
collecting the rows; "with start-up" adds starting the pool or the cluster.
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

from flexctrl.paper.sweeps import run_row
from flexctrl.studies.executors import _dask, _pool, _serial, dask_client


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=12, help="runs per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="repeats (median)")
    args = parser.parse_args()
    # Fig. 6: PFVS with the paper's parameters; distinct seeds only make distinct rows
    runs = [{"controller": "PFVS", "seed": i} for i in range(args.runs)]
    run_row(runs[0])  # warm up this process (URDF load, imports)

    serial = [timed(lambda: list(_serial(run_row, runs))) for _ in range(args.repeats)]
    pool = [timed(lambda: list(_pool(run_row, runs, 2))) for _ in range(args.repeats)]
    warm = []
    with ProcessPoolExecutor(max_workers=2) as executor:
        list(executor.map(run_row, runs[:2]))  # started and warmed
        for _ in range(args.repeats):
            warm.append(timed(lambda: list(executor.map(run_row, runs))))
    dask_total, dask_runs = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        with dask_client("local", 2) as client:
            client.run(run_row, runs[0])  # warm the workers, like the pool's first runs
            dask_runs.append(timed(lambda: list(_dask(run_row, runs, client))))
        dask_total.append(time.perf_counter() - start)

    n = args.runs
    s, p, w, d = (statistics.median(x) for x in (serial, pool, warm, dask_runs))
    dt = statistics.median(dask_total)
    print(f"Fig. 6 scenario (PFVS, 6 s at 1 ms), {n} runs, median of {args.repeats}:")
    print(f"  serial                         {n / s:6.2f} runs/s  ({s / n * 1e3:.0f} ms/run)")
    print(f"  process pool, 2 workers        {n / p:6.2f} runs/s  (speed-up {s / p:.2f}x, "
          "with start-up; target >= 1.7x)")
    print(f"  process pool, started, warm    {n / w:6.2f} runs/s  (speed-up {s / w:.2f}x)")
    print(f"  Dask LocalCluster, 2 workers   {n / d:6.2f} runs/s  (speed-up {s / d:.2f}x; "
          f"{(d - w) / n * 1e3:+.0f} ms/run against the warm pool)")
    print(f"  Dask incl. cluster start/stop  {n / dt:6.2f} runs/s  "
          f"({dt - d:.1f} s to start and close the cluster)")


if __name__ == "__main__":
    main()
