"""``flexctrl sweep SPEC``: run a sweep spec (the paper robot, or any arm on a mount)
into a results CSV, then its map PNG or its Markdown table."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import InputError
from .common import _execution_options, _out_folder, positive_int


def cmd_sweep(args) -> int:
    """``flexctrl sweep SPEC``: run a sweep spec (a TOML file or a shipped name)."""
    from ..paper.maps import save_map
    from ..studies import load_spec, run_sweep

    spec = load_spec(args.spec, max_runs=args.max_runs)
    out = _out_folder(Path(args.out) if args.out else Path("results") / spec.name)
    robot = spec.scenario == "robot"
    if args.table:
        return _print_table(spec, out)
    start = time.perf_counter()
    res = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress, limit=args.limit)
    if robot:
        done = sum(all(r[f"status{s}"] == "completed" for s in ("", "_reference", "_rigid"))
                   for r in res.rows)
        summary = f"{done} with all three runs completed"
    else:
        summary = f"{sum(r['bounded'] for r in res.rows)} bounded"
    print(f"{spec.name}: {len(res.rows)} of {spec.count} runs in {res.path} "
          f"({res.ran} run now, {res.skipped} already there; {summary}; "
          f"{time.perf_counter() - start:.1f} s)")
    if res.complete and robot:
        _print_table(spec, out)
    elif res.complete:
        print(f"wrote {save_map(spec, res.rows, out)}")
    else:
        print("incomplete: run the same command again to finish (rows written are kept)")
    return 0


def _print_table(spec, out: Path) -> int:
    """Print a robot sweep's Markdown table (:func:`flexctrl.studies.arms_table.arms_table`)
    of the rows in ``out`` and write it to ``out/<spec name>.md``."""
    from .._atomic import write_text_atomically
    from ..studies import read_rows
    from ..studies.arms_table import arms_table
    from ..studies.engine import RESULTS_NAME

    if spec.scenario != "robot":
        raise InputError(f"--table: spec {spec.name!r} is a paper-robot sweep; its summary is "
                         "the map PNG (--table is for robot sweeps)")
    keys = {spec.kind.row_key(p) for p in spec.runs()}
    rows = [r for r in read_rows(out / RESULTS_NAME, spec.kind) if r["key"] in keys]
    if not rows:
        raise InputError(f"--table: no rows of spec {spec.name!r} in {out / RESULTS_NAME}; run "
                         f"'flexctrl sweep {spec.name}' first")
    table = arms_table(rows)
    path = write_text_atomically(out / f"{spec.name}.md", table + "\n")
    print(table)
    print(f"wrote {path} ({len(rows)} of {len(keys)} runs)")
    return 0


def add_sweep(sub, help_text: str) -> None:
    """``flexctrl sweep``'s parser."""
    s = sub.add_parser("sweep", help=help_text,
                       description="Run the runs of a sweep spec that OUT/results.csv does not "
                                   "hold yet (one row per run, written as it finishes). Rerun "
                                   "the same command to resume. A spec describes one of two "
                                   "scenarios: the paper's robot (Sec. 5.1: planar 3-link arm "
                                   "on a 1-DOF base; parameters in "
                                   "flexctrl.studies.PARAMETERS), then OUT/<spec name>.png is "
                                   "drawn; or any arm on a compliant mount ([sweep] scenario = "
                                   "\"robot\", or a spec that sets arm, mount, ...; parameters in "
                                   "flexctrl.studies.arms.PARAMETERS: arm, mount, posture, "
                                   "push_axis, controller, ...), where each row runs the VS "
                                   "controller, its no-VS reference and the rigid arm, and "
                                   "OUT/<spec name>.md gets a Markdown table.")
    from ..studies.spec import _shipped_by_scenario

    s.add_argument("spec", help=f"a TOML spec file, or a shipped spec: {_shipped_by_scenario()}")
    s.add_argument("--table", action="store_true",
                   help="robot sweeps: run nothing, print the Markdown table of the rows in "
                        "OUT (and write OUT/<spec name>.md)")
    s.add_argument("--out", default=None,
                   help="output folder, created if missing (default: results/<spec name>)")
    s.add_argument("--limit", type=positive_int, default=None,
                   help="stop after this many new runs, >= 1 (default: no limit; rerun to "
                        "resume)")
    s.add_argument("--max-runs", type=positive_int, default=None,
                   help="allow a spec of up to this many runs (default: the spec's [sweep] "
                        "max_runs, else 10000); the count is checked before any run")
    _execution_options(s)
    s.set_defaults(func=cmd_sweep)


#: The parser of each command here.
PARSERS = {"sweep": add_sweep}
