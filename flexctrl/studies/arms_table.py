"""The summary of a finished robot sweep (:mod:`~flexctrl.studies.arms`): one Markdown
table, per arm, mount and controller (``flexctrl sweep --table``)."""

from __future__ import annotations

import math
import statistics
from collections import defaultdict

from .arms import _RUNS, ARMS, AXES


def _median(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None and not math.isnan(v)]
    return statistics.median(known) if known else None


def _ratio(num, den) -> float | None:
    if num is None or den is None:
        return None
    return num / den if den > 0 else math.inf


def arms_table(rows: list[dict], min_share: float = 0.05) -> str:
    """One Markdown table of a robot sweep's rows: per arm, mount and controller the
    cases whose three runs completed, the worst hand error (mm), per base axis the
    median late-RMS ratios no-VS / VS and rigid / VS (> 1: VS leaves less late
    vibration) over the completed cases where that axis carries at least
    ``min_share`` of the rigid run's late spring energy (an axis the push hardly
    moves would compare noise: "-" where no case qualifies), the cases whose no-VS
    reference grows late, and the worst spring-energy fraction of the VS and rigid
    runs."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["arm"], r["mount"], r["controller"])].append(r)
    axes = [a for a in AXES if any(r.get(f"late_rms_{a}") is not None for r in rows)]

    def fmt(v, spec=".2g"):
        return "-" if v is None else "inf" if math.isinf(v) else format(v, spec)

    head = ["arm", "mount", "controller", "completed", "worst hand error [mm]",
            *(f"{a}: no-VS/VS, rigid/VS" for a in axes), "no-VS growing",
            "worst energy fraction VS (rigid)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (arm, mount, controller), rs in groups.items():
        done = [r for r in rs if all(r[f"status{s}"] == "completed" for s in _RUNS)]
        errors = [r["max_hand_error"] for r in rs if r["max_hand_error"] is not None]
        cells = [ARMS[arm].label if arm in ARMS else arm, mount, controller,
                 f"{len(done)}/{len(rs)}",
                 fmt(1e3 * max(errors) if errors else None, ".3g")]
        for a in axes:
            if all(r.get(f"late_rms_{a}") is None for r in rs):
                cells.append("-")
                continue
            moved = [r for r in done if (r[f"energy_share_{a}"] or 0.0) >= min_share]
            if not moved:
                cells.append("-")
                continue
            no_vs = _median([_ratio(r[f"late_rms_reference_{a}"], r[f"late_rms_{a}"])
                             for r in moved])
            rigid = _median([_ratio(r[f"late_rms_rigid_{a}"], r[f"late_rms_{a}"])
                             for r in moved])
            cells.append(f"{fmt(no_vs)}, {fmt(rigid)}")
        cells.append(str(sum(1 for r in rs if r["growing_reference"] == 1)))
        vs_f = [r["energy_fraction"] for r in rs if r["energy_fraction"] is not None]
        rg_f = [r["energy_fraction_rigid"] for r in rs if r["energy_fraction_rigid"] is not None]
        cells.append(f"{fmt(max(vs_f) if vs_f else None)} "
                     f"({fmt(max(rg_f) if rg_f else None)})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
