"""Vibration suppression on every arm of the shipped ``arms`` sweep, against the bars of
the "every arm" issue, read from the sweep's results.

Run:  flexctrl sweep arms --workers 2 --out results/arms      (about 10 min on 2 cores)
      python benchmarks/bench_arms.py results/arms/results.csv

For each (arm, mount, controller) it counts the cases (3 postures x 3 or 4 pushes) that
meet each bar, against each reference (``no VS``: the controller's own hand + posture
stack without VS; ``rigid``: the arm held rigid), with a base axis "significant" when it
carries at least 5 % of that reference's late spring energy (1/2 K dx^2 averaged over
the late window, [2.5, 4] s):

* completed: the VS run reached its end;
* hand: PIVS's largest end-tip error at most 1 mm (PFVS lets the hand move along its
  path: not counted);
* no worse: no significant axis with a larger late RMS than the reference's;
* x-y-z mounts: every significant axis's late RMS at least 10x below the reference's,
  and the base's spring energy from 1.5 s after the push under 0.04 % of its post-push
  peak (2 % in amplitude);
* 6-DOF mounts: the late base energy at least 3x below the reference's.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from flexctrl.studies import arms
from flexctrl.studies.engine import read_rows


def _stiffness(mount: str) -> dict[str, float]:
    m = arms.MOUNTS[mount]
    return {a: (m.rotational_stiffness if a.startswith("r") else m.stiffness) for a in m.axes}


def bars(row: dict, ref: str) -> dict[str, bool]:
    """The issue's bars for one row against ``ref`` (``"reference"`` or ``"rigid"``)."""
    K = _stiffness(row["mount"])
    axes = arms.MOUNTS[row["mount"]].axes
    late = {a: row[f"late_rms_{a}"] for a in axes}
    base = {a: row[f"late_rms_{ref}_{a}"] for a in axes}
    energy = {a: 0.5 * K[a] * base[a] ** 2 for a in axes}
    total = sum(energy.values())
    significant = [a for a in axes if total > 0 and energy[a] >= 0.05 * total]
    completed = row["status"] == "completed"
    out = {"completed": completed,
           "hand": row["controller"] != "PIVS" or (row["max_hand_error"] is not None
                                                    and row["max_hand_error"] <= 1e-3),
           "no worse": completed and all(late[a] <= base[a] for a in significant)}
    if row["mount"].startswith("xyz"):
        out["10x"] = completed and all(late[a] * 10 <= base[a] for a in significant)
        fraction = row["energy_fraction"]
        out["energy 0.04 %"] = fraction is not None and fraction <= 4e-4
    else:
        out["3x energy"] = completed and row["late_energy"] * 3 <= row[f"late_energy_{ref}"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="results.csv of `flexctrl sweep arms`")
    args = parser.parse_args()
    rows = read_rows(Path(args.results))
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["arm"], row["mount"], row["controller"])].append(row)
    names = ["completed", "hand", "no worse", "10x", "energy 0.04 %", "3x energy"]
    print("| arm | mount | controller | cases | " + " | ".join(
        f"{n} (no VS / rigid)" for n in names) + " |")
    print("|---|---|---|---|" + "---|" * len(names))
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])
    for (arm, mount, controller), group in groups.items():
        cells = []
        for name in names:
            counts = []
            for ref in ("reference", "rigid"):
                met = [bars(r, ref).get(name) for r in group]
                counts.append(None if met[0] is None else sum(bool(m) for m in met))
            if counts[0] is None:
                cells.append("-")
                continue
            cells.append(f"{counts[0]} / {counts[1]}")
            totals[name][0] += counts[0]
            totals[name][1] += counts[1]
            totals[name][2] += len(group)
        print(f"| {arms.ARMS[arm].label} | {mount} | {controller} | {len(group)} | "
              + " | ".join(cells) + " |")
    print()
    for name in names:
        a, b, n = totals[name]
        print(f"{name}: {a} of {n} cases against no VS, {b} of {n} against the rigid arm")


if __name__ == "__main__":
    main()
