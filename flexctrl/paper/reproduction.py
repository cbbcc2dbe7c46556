"""Reproduce the paper's figures and the maps around them, as files.

``reproduce(["fig4", ...], out)`` runs each study, writes ``<figure>.png`` and
``<figure>.npz`` (the trajectory; its keys are listed in ``NPZ_KEYS``) and returns
the metrics. Each figure's files are written as a set (see :func:`reproduce`), so an
interrupted run never leaves a figure half-updated. ``beta_max_map`` and ``push_map``
sweep one parameter through the sweep engine (:func:`flexctrl.studies.run_sweep`: every
core, restartable, rows in a CSV) and draw one PNG each.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._atomic import write_text_atomically
from ..analysis import (
    GrossMotionMetrics,
    VSMetrics,
    gross_motion_metrics,
    gross_motion_table,
    metrics_table,
    vs_metrics,
)
from ..errors import InputError
from ..sim.signals import BETA, CLAMPED, DET_A, DET_B, END_TIP_ERROR, F_M_REF, QDD_REF
from ..sim.trajectory import Trajectory
from ..studies.engine import run_sweep
from ..studies.spec import parse_spec
from ..views._meshcat_server import DEFAULT_HOST
from . import figures as plots
from .rlm import rlm_area
from .robot import paper_robot
from .scenarios import SEC51_FIGURES, GrossMotionStudy, VSStudy

#: What a figure's ``.npz`` holds: the core arrays and a Sec. 5.1 run's signals (Fig. 7's
#: add ``phase`` and :func:`~flexctrl.scenarios.moment_monitor`'s; every signal:
#: :data:`flexctrl.signals.SIGNALS`).
NPZ_KEYS = {
    "t": "sample times, s",
    "q": "configuration (base deflection, q1, q2, q3), m and rad",
    "v": "generalized velocity, m/s and rad/s",
    "tau": "joint torque, N m",
    "f_ext": "base disturbance, N",
    "base_deflection": "base deflection from rest, m",
    END_TIP_ERROR: "x_e^des - x_e, columns x and y, m",
    DET_A: "det [J_e; h_bm], kg m^3",
    BETA: "Singularity-Consistent beta, 1/(kg m^3) (NaN for PFVS)",
    DET_B: "PFVS only: sqrt(det(B B^T)), B = [J_ey; h_bm], kg m^2",
    F_M_REF: "reference imposed force, N",
    QDD_REF: "reference joint accelerations, rad/s^2",
    CLAMPED: "1 where beta was clamped at +/- beta_max",
    "metadata": "JSON: the run's parameters, status and message",
}

TITLES = {
    "PIVS": "pseudoinverse VS (PIVS), Eq. (14)",
    "RLVS": "reactionless VS (RLVS), Eq. (13)",
    "PFVS": "path-following VS (PFVS), Eq. (15)",
}


Metrics = VSMetrics | GrossMotionMetrics


@dataclass(frozen=True)
class FigureSpec:
    """How to make one figure: a function of the output folder (and options) that
    writes its files and returns their metrics."""

    name: str
    description: str
    make: Callable[[Path, dict], list[Metrics]]
    runs: tuple[str, ...] = ()


def _sec51(fig: str) -> FigureSpec:
    controller = SEC51_FIGURES[fig]

    def make(out: Path, options: dict) -> list[Metrics]:
        study = VSStudy(controller, **options)
        traj = study.run()
        traj.save(out / f"{fig}.npz")
        b = f"{study.beta_max:.1e}".replace("e+0", "e").replace(".0e", "e")
        beta = rf", $\beta_{{max}}$ = {b}" if controller != "PFVS" else ""
        title = (f"Fig. {fig[3:]}: {TITLES[controller]}{beta}; "
                 f"{abs(study.push):g} N push for 50 ms at t = 1 s")
        plots.save(plots.vs_figure(traj, title), out / f"{fig}.png")
        return [vs_metrics(traj, controller)]

    return FigureSpec(fig, f"Sec. 5.1, {TITLES[controller]}", make, (fig,))


#: The Fig. 7 runs: file suffix, label, study parameters.
FIG7_RUNS: tuple[tuple[str, str, dict[str, object]], ...] = (
    ("", "planned f_m_des, switch at 4 s", {}),
    ("_auto", "planned f_m_des, automatic switch", {"switch": "auto"}),
    ("_literal", "paper's f_m_des = -0.25 N for 2 s", {"profile": "literal"}),
)


def _fig7(out: Path, options: dict) -> list[Metrics]:
    robot = paper_robot()
    metrics: list[Metrics] = []
    area0 = goal_range = None
    for suffix, label, params in FIG7_RUNS:
        study = GrossMotionStudy(**{**params, **{k: v for k, v in options.items()
                                                 if k in ("beta_max", "control_period")}})
        result = study.run(robot, goal_range)
        goal_range = result.goal_range
        traj = result.trajectory
        traj.metadata["report"] = result.report
        traj.save(out / f"fig7{suffix}.npz")
        if area0 is None:
            area0 = rlm_area(robot, traj.arm_q()[0])
        area1 = (rlm_area(robot, traj.arm_q()[result.switch_index])
                 if result.switch_index is not None else None)
        title = (f"Fig. 7: gross path-following VS motion strategy ({label}); "
                 f"{abs(study.push):g} N push at t = 1 s")
        plots.save(plots.gross_motion_figure(traj, title, result.goal, area0, area1),
                   out / f"fig7{suffix}.png")
        metrics.append(gross_motion_metrics(traj, label, result.goal, area0, area1,
                                            result.switch_time))
    return metrics


FIGURES: dict[str, FigureSpec] = {fig: _sec51(fig) for fig in SEC51_FIGURES}
FIGURES["fig7"] = FigureSpec("fig7", "Sec. 5.2, gross path-following VS motion strategy "
                             "(planned, automatic switch, literal)", _fig7,
                             tuple(f"fig7{suffix}" for suffix, _, _ in FIG7_RUNS))


def reproduce(names: Sequence[str] | None = None, out: str | Path = "results",
              html: bool = False, host: str = DEFAULT_HOST, **options) -> list[Metrics]:
    """Write the named figures (all if None) into ``out``; return their metrics.

    Args:
        names: figure names (``fig4`` ... ``fig7``).
        out: output folder.
        html: also write a self-contained HTML animation next to each run's PNG.
        host: address the temporary Meshcat server of ``html`` listens on (default
            127.0.0.1; another host exposes the scene to that network meanwhile).
        **options: for every study (e.g. ``beta_max=300``; Fig. 7 takes
            ``beta_max`` and ``control_period``).

    Files are written so that an interrupt (Ctrl-C, SIGTERM, a crash) never leaves a
    half-updated figure: each figure's files (``.npz``, ``.png``, optional ``.html``)
    are written into a hidden staging folder in ``out`` and renamed into place together
    once all of them exist; ``metrics.md`` is written atomically at the end. While the
    run goes on, ``out/INCOMPLETE`` says which figures are written and which are not
    (their previous files, if any, are untouched); it is removed when everything,
    ``metrics.md`` included, is written. A staging folder left by a killed run is
    removed by the next run.
    """
    names = list(FIGURES) if not names else list(names)
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise InputError(f"unknown figure(s) {unknown}; available: {sorted(FIGURES)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(f"{STAGING_PREFIX}*"):  # left by a killed run
        shutil.rmtree(stale, ignore_errors=True)
    metrics: list[Metrics] = []
    done: list[str] = []
    for name in names:
        _mark_incomplete(out, names, done)
        spec = FIGURES[name]
        staging = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{name}-", dir=out))
        try:
            made = spec.make(staging, options)
            metrics.extend(made)
            _write_metrics(staging / f"{name}{METRICS_SUFFIX}", made)
            if html:
                for run in spec.runs:
                    write_animation(Trajectory.load(staging / f"{run}.npz"),
                                    staging / f"{run}.html", host=host)
            for file in sorted(staging.iterdir()):  # the set, renamed in one go
                if file.is_file() and not file.name.startswith("."):
                    os.replace(file, out / file.name)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        done.append(name)
    _mark_incomplete(out, names, done)
    # metrics.md covers every figure in ``out``: this run's and those of earlier runs
    text = tables(_read_metrics(out))
    if text:
        write_text_atomically(out / "metrics.md", text + "\n")
    with contextlib.suppress(FileNotFoundError):
        (out / INCOMPLETE).unlink()
    return metrics


#: Each figure's metrics, written with its files (data, as JSON), read into metrics.md.
METRICS_SUFFIX = ".metrics.json"


def _write_metrics(path: Path, metrics: Sequence[Metrics]) -> None:
    rows = [{"kind": type(m).__name__, **asdict(m)} for m in metrics]
    write_text_atomically(path, json.dumps(rows, indent=1) + "\n")


def _read_metrics(out: Path) -> list[Metrics]:
    """The metrics of every figure whose metrics file is in ``out``, in figure order
    (a file that does not parse is skipped: metrics.md then lacks that figure)."""
    kinds = {"VSMetrics": VSMetrics, "GrossMotionMetrics": GrossMotionMetrics}
    metrics: list[Metrics] = []
    for name in FIGURES:
        path = out / f"{name}{METRICS_SUFFIX}"
        try:
            rows = json.loads(path.read_text())
            made = [kinds[row.pop("kind")](**row) for row in rows]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        metrics.extend(made)
    return metrics


#: The marker file ``reproduce`` keeps in the output folder while it runs.
INCOMPLETE = "INCOMPLETE"
#: Prefix of the hidden folders a figure's files are staged in.
STAGING_PREFIX = ".flexctrl-staging-"


def _mark_incomplete(out: Path, names: Sequence[str], done: Sequence[str]) -> None:
    """Write ``out/INCOMPLETE``: which figures of this run are written and which not."""
    todo = [n for n in names if n not in done]
    lines = [f"flexctrl reproduce {' '.join(names)} started writing here "
             f"({time.strftime('%Y-%m-%d %H:%M:%S')}) and has not finished.",
             "Each figure's files are replaced as a set: a figure listed as not yet written",
             "still has its previous files (if any), consistent with each other.", "",
             f"written: {', '.join(done) or '(none)'}",
             f"not yet written: {', '.join(todo) or '(none)'}",
             "metrics.md: not yet updated for this run"]
    write_text_atomically(out / INCOMPLETE, "\n".join(lines) + "\n")


def tables(metrics: Sequence[Metrics]) -> str:
    """The Markdown tables of a list of metrics (Sec. 5.1 and Sec. 5.2 apart)."""
    vs = [m for m in metrics if isinstance(m, VSMetrics)]
    gross = [m for m in metrics if isinstance(m, GrossMotionMetrics)]
    parts = []
    if vs:
        parts.append("Sec. 5.1 (Figs. 4-6)\n\n" + metrics_table(vs))
    if gross:
        parts.append("Sec. 5.2 (Fig. 7)\n\n" + gross_motion_table(gross))
    return "\n\n".join(parts)


# ------------------------------------------------------------------- sweeps


@dataclass(frozen=True)
class MapCell:
    """One run of a map, as its figure shows it.

    Attributes:
        controller: ``"PIVS"``, ``"RLVS"`` or ``"PFVS"``.
        bounded: whether the run stayed within the study's bounds.
        settling_time: 2 % settling time of the base after the push, s (None if not).
        stop_time: when a diverged run was stopped, s (None if bounded).
    """

    controller: str
    bounded: bool
    settling_time: float | None
    stop_time: float | None


def _map(out: str | Path, name: str, title: str, parameter: str, values: np.ndarray,
         controllers: Sequence[str], duration: float,
         workers: int | None) -> dict[str, list[MapCell]]:
    """The runs of a map through the sweep engine (the one that runs ``flexctrl
    sweep``: restartable, its rows in ``out/<name>/results.csv``), per controller in
    the order of ``values``."""
    spec = parse_spec({"sweep": {"name": name, "title": title, "scenario": "paper"},
                       "fixed": {"duration": float(duration)},
                       "grid": {"controller": list(controllers),
                                parameter: [float(x) for x in values]}},
                      source=f"flexctrl map ({name})")
    rows = run_sweep(spec, Path(out) / name, workers=workers, progress=False).rows
    by_run = {(r["controller"], r[parameter]): r for r in rows}
    return {c: [MapCell(c, bool(r["bounded"]), r["settling_time"], r["stop_time"])
                for r in (by_run[(c, float(x))] for x in values)] for c in controllers}


def beta_max_map(out: str | Path = "results", values: Sequence[float] | None = None,
                 controllers: Sequence[str] = ("PIVS", "RLVS"), duration: float = 8.0,
                 workers: int | None = None) -> tuple[Path, dict[str, list[MapCell]]]:
    """Outcome of the Sec. 5.1 run against beta_max (1e1 .. 1e5 by default); the runs
    go through the sweep engine into ``out/map-beta-max/results.csv``."""
    grid = np.logspace(1, 5, 17) if values is None else np.asarray(values, dtype=float)
    results = _map(out, "map-beta-max", "outcome against beta_max", "beta_max", grid,
                   controllers, duration, workers)
    fig = plots.beta_max_map_figure(grid, results, duration)
    path = plots.save(fig, Path(out) / "map_beta_max.png")
    return path, results


def push_map(out: str | Path = "results", pushes: Sequence[float] | None = None,
             controllers: Sequence[str] = ("PIVS", "RLVS", "PFVS"), duration: float = 6.0,
             workers: int | None = None) -> tuple[Path, dict[str, list[MapCell]]]:
    """Outcome of each controller against the push's magnitude and sign; the runs go
    through the sweep engine into ``out/map-push/results.csv``."""
    grid = (np.array([-6.0, -4.5, -3.0, -2.0, -1.0, -0.5, 0.5, 1.0, 2.0, 3.0, 4.5, 6.0])
            if pushes is None else np.asarray(pushes, dtype=float))
    results = _map(out, "map-push", "outcome against the push", "push", grid, controllers,
                   duration, workers)
    fig = plots.push_map_figure(grid, results, duration)
    path = plots.save(fig, Path(out) / "map_push.png")
    return path, results


# ------------------------------------------------------------ animations


def decorations(traj, robot=None) -> dict:
    """Overlays for a saved run of the paper's studies, for
    :meth:`flexctrl.viz.MeshcatView.animate`: the held point or the path, the goal
    and the initial RLM area (Fig. 7)."""
    robot = paper_robot() if robot is None else robot
    study = traj.metadata.get("study", {})
    x0 = robot.state(traj.q[0]).end_tip_position
    along = np.array([1.0, 0.0, 0.0])
    out: dict = {}
    if "goal" in traj.metadata:  # Fig. 7
        goal = np.array(traj.metadata["goal"])
        out["goal"] = goal
        out["desired_path"] = np.array([x0 + 0.05 * along, goal - 0.05 * along])
        out["rlm_points"] = rlm_area(robot, traj.arm_q()[0]).end_tip
    elif study.get("controller") == "PFVS":
        out["desired_path"] = np.array([x0 - 0.15 * along, x0 + 0.15 * along])
    elif study.get("controller"):
        out["goal"] = x0
    return out


def write_animation(traj, path: str | Path, *, exaggeration: float = 10.0,
                    viewer=None, host: str = DEFAULT_HOST) -> Path:
    """A self-contained HTML animation of a saved study run, with its overlays;
    ``host`` is the address of the temporary Meshcat server (see
    :func:`flexctrl.viz.export_html`)."""
    from ..views.html import export_html  # meshcat is only needed here

    robot = paper_robot()
    return export_html(traj, path, robot=robot, viewer=viewer, host=host,
                       exaggeration=exaggeration, **decorations(traj, robot))
