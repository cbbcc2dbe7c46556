"""The comparison study: the paper's three controllers and the four predecessors
([5]-[8]) on the same disturbances, as shipped specs run by the sweep engine, and a
Markdown summary of what was measured.

:data:`COMPARE_SPECS` are the questions: ``compare-push`` (which controller holds for
which push), ``compare-thresholds`` (the working range of [7]'s and [8]'s thresholds),
``compare-model-error`` (+/-20 % arm mass and base stiffness error) and
``compare-noise`` (accelerometer noise). :func:`run_comparison` runs them into
``out/<spec>/`` (CSV and map PNG each) and writes ``out/comparison.md``.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from .._atomic import write_text_atomically
from ..studies.engine import run_sweep
from ..studies.spec import load_spec
from .maps import save_map
from .sweeps import CONTROLLER_LABELS

#: The comparison's specs, one per question.
COMPARE_SPECS = ("compare-push", "compare-thresholds", "compare-model-error", "compare-noise")


def _label(row: dict) -> str:
    name = CONTROLLER_LABELS[row["controller"]]
    if row["controller"] in ("PIVS", "RLVS", "RLM", "VSOFF", "VSMC"):
        name += f", beta_max {row['beta_max']:.3g}"
    if row["controller"] in ("VSOFF", "VSMC"):
        name += f", threshold {row['threshold']:.3g}"
    return name


def _pushes(rows: list[dict], sign: float) -> str:
    side = sorted((r for r in rows if r["push"] * sign > 0), key=lambda r: abs(r["push"]))
    held = [abs(r["push"]) for r in side if r["bounded"]]
    if not side:
        return "-"
    if len(held) == len(side):
        return f"all ({len(side)}/{len(side)})"
    if not held:
        return f"none (0/{len(side)})"
    return f"{', '.join(f'{p:g}' for p in held)} N ({len(held)}/{len(side)})"


def push_table(rows: list[dict]) -> str:
    """Per controller: the pushes (N) it held toward -x and +x, and the median time of
    divergence of the others."""
    groups = defaultdict(list)
    for r in rows:
        groups[_label(r)].append(r)
    lines = ["| controller | held, push toward -x | held, push toward +x | "
             "median settling time of held runs [s] | median divergence time [s] |",
             "|---|---|---|---|---|"]
    for label, g in groups.items():
        settle = sorted(r["settling_time"] for r in g if r["bounded"]
                        and r["settling_time"] is not None)
        stop = sorted(r["stop_time"] for r in g if not r["bounded"])
        lines.append(f"| {label} | {_pushes(g, -1)} | {_pushes(g, 1)} | "
                     f"{_median(settle)} | {_median(stop)} |")
    return "\n".join(lines)


def _median(values: list) -> str:
    if not values:
        return "-"
    n = len(values)
    m = values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])
    return f"{m:.3g}"


def threshold_table(rows: list[dict]) -> str:
    """Per switching controller, hysteresis and push: the thresholds (kg m^3) at which
    the run stayed bounded."""
    groups = defaultdict(list)
    for r in rows:
        groups[(r["controller"], r["hysteresis"], r["push"])].append(r)
    lines = ["| controller | hysteresis (on/off) | push [N] | bounded at thresholds "
             "[kg m^3] | of | settled (2 %) within the run |",
             "|---|---|---|---|---|---|"]
    for (c, h, p), g in groups.items():
        g = sorted(g, key=lambda r: r["threshold"])
        held = [r["threshold"] for r in g if r["bounded"]]
        settled = [r["threshold"] for r in g if r["bounded"] and r["settling_time"] is not None]
        lines.append(f"| {CONTROLLER_LABELS[c]} | {h:g} | {p:+g} | {_ranges(held, g)} | "
                     f"{len(g)} | {_ranges(settled, g)} |")
    return "\n".join(lines)


def _ranges(values: list[float], group: list[dict]) -> str:
    """Contiguous runs of the sweep's threshold values, as 'a-b' intervals."""
    if not values:
        return "none"
    all_values = [r["threshold"] for r in group]
    spans, start, prev = [], None, None
    for v in all_values:
        if v in values:
            start = v if start is None else start
            prev = v
        elif start is not None:
            spans.append((start, prev))
            start = None
    if start is not None:
        spans.append((start, prev))
    return ", ".join(f"{a:.2g}" if a == b else f"{a:.2g} to {b:.2g}" for a, b in spans)


def robustness_table(model_rows: list[dict], noise_rows: list[dict]) -> str:
    """Per controller: bounded runs under each mass / stiffness error and each
    accelerometer noise level."""
    def key(r):
        return _label({**r, "threshold": r["threshold"]})

    masses = sorted({r["mass_scale"] for r in model_rows})
    stiff = sorted({r["stiffness_scale"] for r in model_rows})
    noises = sorted({r["accel_noise"] for r in noise_rows})
    head = ([f"mass x{m:g}" for m in masses] + [f"K_b x{s:g}" for s in stiff]
            + [f"noise {n:g} m/s^2" for n in noises])
    lines = ["| controller | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    labels = list(dict.fromkeys(key(r) for r in model_rows + noise_rows))
    for label in labels:
        cells = []
        for m in masses:
            g = [r for r in model_rows if key(r) == label and r["mass_scale"] == m]
            cells.append(f"{sum(r['bounded'] for r in g)}/{len(g)}")
        for s in stiff:
            g = [r for r in model_rows if key(r) == label and r["stiffness_scale"] == s]
            cells.append(f"{sum(r['bounded'] for r in g)}/{len(g)}")
        for n in noises:
            g = [r for r in noise_rows if key(r) == label and r["accel_noise"] == n]
            cells.append(f"{sum(r['bounded'] for r in g)}/{len(g)}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_comparison(out: str | Path = "results/compare", *, workers: int | None = None,
                   scheduler: str | None = None, progress: bool = True) -> Path:
    """Run the comparison's specs into ``out`` and write ``out/comparison.md``.

    Returns:
        The path of ``comparison.md``.
    """
    from ..studies.executors import check_scheduler, check_workers

    workers = check_workers(workers)  # checked (and capped, saying so) once, before any run
    check_scheduler(scheduler)
    out = Path(out)
    rows = {}
    for name in COMPARE_SPECS:
        spec = load_spec(name)
        res = run_sweep(spec, out / name, workers=workers, scheduler=scheduler,
                        progress=progress)
        save_map(spec, res.rows, out / name)
        rows[name] = res.rows
    text = "\n\n".join([
        "### Which controller holds for which push (compare-push)\n\n"
        + push_table(rows["compare-push"]),
        "### Working range of the switching thresholds (compare-thresholds)\n\n"
        + threshold_table(rows["compare-thresholds"]),
        "### Model error and accelerometer noise (compare-model-error, compare-noise): "
        "bounded runs / runs, 3 N push\n\n"
        + robustness_table(rows["compare-model-error"], rows["compare-noise"]),
    ])
    return write_text_atomically(out / "comparison.md", text + "\n")
