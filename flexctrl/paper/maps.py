"""The map of a sweep: outcome over the spec's two axes.

Each cell of the map (one x value, one y value - or one combination of the y
parameters) collects the runs that share them (e.g. several noise seeds). Its marker
says how they went: a green circle if every run was bounded and its base settled, an
orange square if every run stayed bounded but some did not settle within the run, a
red cross if every run diverged, a purple diamond for a mix; the number of bounded
runs over runs is written next to it when a cell holds more than one run. A bounded
cell also shows the median settling time (s), a diverged one the median time of
divergence (s).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..studies.spec import SweepSpec
from ..views import figures as plots
from .sweeps import CONTROLLER_LABELS, PARAMETERS

_STYLES = {
    "settled": {"marker": "o", "color": "tab:green", "label": "bounded, base settled (2 %)"},
    "bounded": {"marker": "s", "color": "tab:orange",
                "label": "bounded, base not settled within the run"},
    "mixed": {"marker": "D", "color": "tab:purple", "label": "some runs diverged"},
    "diverged": {"marker": "X", "color": "tab:red", "label": "diverged (stopped)"},
}


def axis_label(name: str) -> str:
    """A parameter's axis label with its unit."""
    unit = PARAMETERS[name].unit
    return f"{name} [{unit}]" if unit else name


def _fmt(name: str, value) -> str:
    if name == "controller":
        return CONTROLLER_LABELS.get(value, value)
    if isinstance(value, float):
        return (f"{value:+.3g}" if name in ("push", "accel_bias", "velocity_bias")
                else f"{value:.3g}")
    return str(value)


def _ylabel(names: list[str], values: tuple) -> str:
    if len(names) == 1:
        return _fmt(names[0], values[0])
    return ", ".join(_fmt(n, v) if n == "controller" else f"{n} {_fmt(n, v)}"
                     for n, v in zip(names, values, strict=True))


def cell_outcome(rows: list[dict]) -> str:
    """``settled``, ``bounded``, ``mixed`` or ``diverged`` for the runs of a cell."""
    bounded = [r["bounded"] for r in rows]
    if all(bounded):
        return "settled" if all(r["settling_time"] is not None for r in rows) else "bounded"
    return "diverged" if not any(bounded) else "mixed"


def _median(values) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(vals)) if vals else None


def map_figure(spec: SweepSpec, rows: list[dict]):
    """The map of ``rows`` over ``spec.plot``'s axes (defaults: the first varied
    parameter on x, the rest combined on y)."""
    varied = spec.varied
    x = spec.plot.get("x") or (varied[0] if varied else "controller")
    ys = list(spec.plot.get("y") or [v for v in varied if v != x and v != "seed"][:2])
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        cells[(r[x], tuple(r[y] for y in ys))].append(r)
    xs = sorted({k[0] for k in cells}, key=lambda v: (isinstance(v, str), v)) \
        if PARAMETERS[x].kind is not str else list(dict.fromkeys(r[x] for r in rows))
    ylabels = list(dict.fromkeys(tuple(r[y] for y in ys) for r in rows))
    numeric_x = PARAMETERS[x].kind is not str
    x_log = bool(spec.plot.get("x_log", False))
    width = 9.0 if len(xs) <= 8 else min(16.0, 5.0 + 0.7 * len(xs))
    fig, ax = plt.subplots(figsize=(width, 1.6 + 0.36 * max(len(ylabels), 2)),
                           layout="constrained")
    used = set()
    for (xv, yv), group in cells.items():
        xpos = xv if numeric_x else xs.index(xv)
        ypos = ylabels.index(yv)
        kind = cell_outcome(group)
        used.add(kind)
        style = _STYLES[kind]
        ax.scatter([xpos], [ypos], marker=style["marker"], color=style["color"], s=70,
                   zorder=3)
        if kind in ("settled", "bounded", "mixed"):
            t = _median(r["settling_time"] for r in group if r["bounded"])
            text = f"{t:.2g}" if t is not None else ""
        else:
            t = _median(r["stop_time"] for r in group)
            text = f"{t:.3g}" if t is not None else ""
        if len(group) > 1:
            text = f"{sum(r['bounded'] for r in group)}/{len(group)}" + (
                f" {text}" if text else "")
        if text:
            ax.annotate(text, (xpos, ypos), textcoords="offset points", xytext=(0, 7),
                        ha="center", fontsize=6.5, color="0.25")
    ax.set_yticks(range(len(ylabels)))
    ax.set_yticklabels([_ylabel(ys, yv) for yv in ylabels] if ys else [""])
    ax.set_ylim(-0.7, len(ylabels) - 0.3)
    ax.invert_yaxis()
    if numeric_x:
        if x_log:
            ax.set_xscale("log")
        ax.set_xticks(xs if len(xs) <= 13 else xs[::2])
        ax.set_xticklabels([_fmt(x, v) for v in (xs if len(xs) <= 13 else xs[::2])],
                           rotation=45 if len(xs) > 8 else 0)
        ax.minorticks_off()
    else:
        ax.set_xticks(range(len(xs)))
        ax.set_xticklabels([_fmt(x, v) for v in xs], rotation=20)
        ax.set_xlim(-0.6, len(xs) - 0.4)
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(" / ".join(axis_label(y) for y in ys) if ys else "")
    ax.grid(True, alpha=0.3, zorder=0)
    handles = [plt.Line2D([], [], linestyle="", marker=_STYLES[k]["marker"],
                          color=_STYLES[k]["color"], markersize=8, label=_STYLES[k]["label"])
               for k in _STYLES if k in used]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              title="outcome (text: settling time /\ntime of divergence, s;\n"
                    "bounded/runs per cell)", title_fontsize=7, frameon=False)
    fixed = _fixed_text(spec, rows, [x, *ys])
    ax.set_title((spec.title or spec.name) + ("\n" + fixed if fixed else ""), fontsize=9)
    return fig


def _fixed_text(spec: SweepSpec, rows: list[dict], shown: list[str]) -> str:
    parts = []
    switching = any(r["controller"] in ("VSOFF", "VSMC") for r in rows)
    for name in ("duration", "push", "beta_max", "threshold", "control_period"):
        if name in shown or not rows or (name == "threshold" and not switching):
            continue
        values = {r[name] for r in rows}
        if len(values) == 1:
            v = next(iter(values))
            unit = PARAMETERS[name].unit
            parts.append(f"{name} = {_fmt(name, v)}{' ' + unit if unit else ''}")
    return "; ".join(parts)


def save_map(spec: SweepSpec, rows: list[dict], out: str | Path) -> Path:
    """Draw the map into ``out/<spec name>.png``."""
    fig = map_figure(spec, rows)
    return plots.save(fig, Path(out) / f"{spec.name}.png")
