"""Trajectory files are data: names checked, crafted/foreign/truncated files refused
before decompressing, saves atomic (a failed save keeps the old file), figure sets."""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper import reproduction
from flexctrl.sim.trajectory import CORE_KEYS
from flexctrl.views import figures as plots

N = 5


def _traj(signals: dict | None = None, **meta) -> fc.Trajectory:
    """A small valid trajectory of the paper robot's sizes (k = 1, n = 3)."""
    return fc.Trajectory(
        t=np.linspace(0.0, 0.004, N), q=np.zeros((N, 4)), v=np.zeros((N, 4)),
        tau=np.zeros((N, 3)), f_ext=np.zeros((N, 1)), base_acceleration=np.zeros((N, 1)),
        base_deflection=np.zeros((N, 1)), signals=signals or {"det_A": np.ones(N)},
        metadata={"k": 1, "n": 3, "nq": 4, "nv": 4, **meta})


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asanyarray(arr), allow_pickle=False)
    return buf.getvalue()


def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _members(traj: fc.Trajectory | None = None, **override) -> dict[str, bytes]:
    """The members of a valid file, with some replaced (None removes one)."""
    traj = traj or _traj()
    arrays = {key: getattr(traj, key) for key in CORE_KEYS}
    meta = {**traj.metadata, "status": "completed", "message": "", "stop_time": None,
            "signal_keys": sorted(traj.signals)}
    out = {f"{k}.npy": _npy(a) for k, a in {**arrays, **traj.signals}.items()}
    out["metadata.npy"] = _npy(np.array(json.dumps(meta)))
    for name, data in override.items():
        if data is None:
            out.pop(f"{name}.npy", None)
        else:
            out[f"{name}.npy"] = data if isinstance(data, bytes) else _npy(data)
    return out


# ------------------------------------------------------------ signal names

BAD_NAMES = ["../../x", "a/b", "..", "a\x00b", "", " det", "det A", "1abc", "t", "q",
             "metadata", "x" * 129, "a.b", "-x"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_signal_names_are_refused_on_save(tmp_path, name):
    traj = _traj({name: np.ones(N)})
    with pytest.raises(InputError) as err:
        traj.save(tmp_path / "run.npz")
    assert repr(name) in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_good_names_round_trip_and_save_returns_the_path_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    traj = _traj({"det_A": np.arange(N, dtype=float), "_x9": np.ones((N, 2))})
    path = traj.save("run")
    assert path == Path("run.npz") and path.is_file()
    assert not Path("run").exists()
    assert traj.save(tmp_path / "sub" / "b.npz") == tmp_path / "sub" / "b.npz"
    back = fc.Trajectory.load(path)
    np.testing.assert_array_equal(back.signals["det_A"], np.arange(N))
    assert back.signals["_x9"].shape == (N, 2)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


# ------------------------------------------------------------ bad files


def _write(tmp_path: Path, kind: str) -> Path:
    """A bad file of the given kind."""
    path = tmp_path / f"{kind}.npz"
    good = tmp_path / "good.npz"
    _traj().save(good)
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("hello, not a zip\n")
    elif kind == "truncated_half":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif kind == "truncated_tail":
        path.write_bytes(good.read_bytes()[:-10])
    elif kind == "foreign_zip":
        _zip(path, {"readme.txt": b"hello", "data.csv": b"1,2,3"})
    elif kind == "foreign_npz":
        np.savez(path, a=np.ones(3), b=np.zeros(2))
    elif kind == "bad_json":
        _zip(path, _members(metadata=np.array("{not json")))
    elif kind == "json_not_object":
        _zip(path, _members(metadata=np.array("[1, 2]")))
    elif kind == "metadata_not_string":
        _zip(path, _members(metadata=np.ones(3)))
    elif kind == "missing_q":
        _zip(path, _members(q=None))
    elif kind == "missing_metadata":
        _zip(path, _members(metadata=None))
    elif kind == "wrong_width_q":
        _zip(path, _members(q=np.zeros((N, 7))))
    elif kind == "q_narrow":
        t = _traj()
        t.metadata.pop("nq")
        _zip(path, _members(t, q=np.zeros((N, 2))))
    elif kind == "nan_q":
        q = np.zeros((N, 4))
        q[2, 1] = np.nan
        _zip(path, _members(q=q))
    elif kind == "inf_tau":
        tau = np.zeros((N, 3))
        tau[0, 0] = np.inf
        _zip(path, _members(tau=tau))
    elif kind == "short_v":
        _zip(path, _members(v=np.zeros((N - 1, 4))))
    elif kind == "t_2d":
        _zip(path, _members(t=np.zeros((N, 2))))
    elif kind == "t_decreasing":
        _zip(path, _members(t=np.linspace(1.0, 0.0, N)))
    elif kind == "object_dtype":
        header = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            header, {"descr": "|O", "fortran_order": False, "shape": (N, 4)})
        _zip(path, _members(q=header.getvalue() + b"x" * 40))
    elif kind == "string_dtype":
        _zip(path, _members(tau=np.full((N, 3), "a")))
    elif kind == "bad_member_name":
        _zip(path, {**_members(), "../../evil.npy": _npy(np.ones(2))})
    elif kind == "non_npy_member":
        _zip(path, {**_members(), "notes.txt": b"x"})
    elif kind == "listed_signal_missing":
        _zip(path, _members(det_A=None))
    elif kind == "signal_wrong_rows":
        _zip(path, _members(det_A=np.ones(N + 3)))
    elif kind == "truncated_member":
        _zip(path, _members(q=_npy(np.zeros((N, 4)))[:-16]))
    elif kind == "bad_npy_magic":
        _zip(path, _members(q=b"not an npy at all"))
    elif kind == "directory":
        path.mkdir()
    else:
        raise AssertionError(kind)
    return path


BAD_FILES = {
    "empty": "is empty", "text": "not a valid .npz", "truncated_half": "not a valid .npz",
    "truncated_tail": "not a valid .npz", "foreign_zip": "not an array",
    "foreign_npz": "missing", "bad_json": "not valid JSON", "json_not_object": "JSON object",
    "metadata_not_string": "metadata must be a JSON string", "missing_q": "missing ['q']",
    "missing_metadata": "missing ['metadata']", "wrong_width_q": "nq = 7",
    "q_narrow": "q must have at least", "nan_q": "q holds NaN", "inf_tau": "tau holds NaN or inf",
    "short_v": "v must have shape", "t_2d": "t must be one-dimensional",
    "t_decreasing": "t must increase", "object_dtype": "objects",
    "string_dtype": "not numbers", "bad_member_name": "../../evil.npy",
    "non_npy_member": "notes.txt", "listed_signal_missing": "det_A",
    "signal_wrong_rows": "det_A", "truncated_member": "q.npy", "bad_npy_magic": "q.npy",
    "directory": "is not a file",
}


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_files_raise_an_input_error_naming_the_file_and_the_problem(tmp_path, kind):
    path = _write(tmp_path, kind)
    with pytest.raises(InputError) as err:
        fc.Trajectory.load(path)
    msg = str(err.value)
    assert path.name in msg, msg
    assert BAD_FILES[kind] in msg, msg


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(InputError, match=r"nope\.npz.*does not exist"):
        fc.Trajectory.load(tmp_path / "nope.npz")


def test_a_member_header_claiming_a_huge_shape_is_refused_before_decompressing(tmp_path,
                                                                              monkeypatch):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**6, 10**6)})
    path = _zip(tmp_path / "bomb.npz", _members(q=header.getvalue() + b"\0" * 64))
    read = []
    monkeypatch.setattr(np.lib.format, "read_array",
                        lambda *a, **k: read.append(1) or np.zeros(0))
    with pytest.raises(InputError, match=r"bomb\.npz.*headers claim 8000000\d+ bytes.*max_bytes"):
        fc.Trajectory.load(path)
    assert read == []  # nothing was decompressed


def test_the_size_limit_is_an_argument(tmp_path):
    path = _traj().save(tmp_path / "run.npz")
    assert len(fc.Trajectory.load(path, max_bytes=10**6)) == N
    with pytest.raises(InputError, match="max_bytes = 100"):
        fc.Trajectory.load(path, max_bytes=100)
    for bad in (0, -1, 1.5, True, "2GB"):
        with pytest.raises(InputError, match="max_bytes"):
            fc.Trajectory.load(path, max_bytes=bad)


def test_metadata_width_checks_catch_a_file_with_q_of_another_robot(tmp_path):
    t = _traj(nq=5)
    path = t.save(tmp_path / "run.npz")
    with pytest.raises(InputError, match=r"run\.npz.*nq = 4.*metadata says 5"):
        fc.Trajectory.load(path)


# ------------------------------------------------------------ atomic saves


def test_a_failed_save_keeps_the_old_file_loadable(tmp_path, monkeypatch):
    path = _traj(tag="old").save(tmp_path / "run.npz")
    before = path.read_bytes()

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", disk_full)
    with pytest.raises(OSError, match="No space"):
        _traj(tag="new").save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert fc.Trajectory.load(path).metadata["tag"] == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_a_failed_rename_keeps_the_old_file(tmp_path, monkeypatch):
    path = _traj(tag="old").save(tmp_path / "run.npz")

    def fail(*args):
        raise OSError(5, "I/O error")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        _traj(tag="new").save(path)
    monkeypatch.undo()
    assert fc.Trajectory.load(path).metadata["tag"] == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_figure_save_is_atomic_and_uses_the_suffix_format(tmp_path, monkeypatch):
    target = tmp_path / "fig.png"
    target.write_bytes(b"old")
    fig = plt.figure()
    monkeypatch.setattr(fig, "savefig", lambda *a, **k: (_ for _ in ()).throw(OSError(28, "full")))
    with pytest.raises(OSError):
        plots.save(fig, target)
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]
    assert not plt.fignum_exists(fig.number)
    assert plots.save(plt.figure(), target) == target
    assert target.read_bytes()[:4] == b"\x89PNG"
    svg = plots.save(plt.figure(), tmp_path / "fig.svg")
    assert b"<svg" in svg.read_bytes()[:400]
    with pytest.raises(InputError, match=r"fig\.xyz"):
        plots.save(plt.figure(), tmp_path / "fig.xyz")


# ------------------------------------------------------------ reproduce sets


def _fake_spec(name: str, fail: bool = False) -> reproduction.FigureSpec:
    def make(out: Path, options: dict):
        _traj(tag="new").save(out / f"{name}.npz")
        if fail:
            raise KeyboardInterrupt
        plots.save(plt.figure(), out / f"{name}.png")
        return []

    return reproduction.FigureSpec(name, "test figure", make, (name,))


def test_an_interrupted_reproduce_leaves_no_half_updated_figure(tmp_path, monkeypatch):
    _traj(tag="old").save(tmp_path / "figA.npz")
    (tmp_path / "figA.png").write_bytes(b"old png")
    monkeypatch.setattr(reproduction, "FIGURES",
                        {"figB": _fake_spec("figB"), "figA": _fake_spec("figA", fail=True)})
    with pytest.raises(KeyboardInterrupt):
        reproduction.reproduce(["figB", "figA"], tmp_path)
    # figA: the old set, untouched; figB: the new set, complete
    assert fc.Trajectory.load(tmp_path / "figA.npz").metadata["tag"] == "old"
    assert (tmp_path / "figA.png").read_bytes() == b"old png"
    assert fc.Trajectory.load(tmp_path / "figB.npz").metadata["tag"] == "new"
    assert (tmp_path / "figB.png").is_file()
    marker = (tmp_path / reproduction.INCOMPLETE).read_text()
    assert "written: figB" in marker and "not yet written: figA" in marker
    assert "metrics.md" in marker
    assert not list(tmp_path.glob(f"{reproduction.STAGING_PREFIX}*"))
    # a complete run removes the marker and any staging folder a killed run left
    (tmp_path / f"{reproduction.STAGING_PREFIX}figA-stale").mkdir()
    monkeypatch.setattr(reproduction, "FIGURES",
                        {"figB": _fake_spec("figB"), "figA": _fake_spec("figA")})
    reproduction.reproduce(["figB", "figA"], tmp_path)
    assert not (tmp_path / reproduction.INCOMPLETE).exists()
    assert fc.Trajectory.load(tmp_path / "figA.npz").metadata["tag"] == "new"
    assert not list(tmp_path.glob(".*"))


def test_metrics_md_is_written_atomically(tmp_path, monkeypatch):
    (tmp_path / "metrics.md").write_text("old metrics\n")
    monkeypatch.setattr(reproduction, "FIGURES", {"figB": _fake_spec("figB")})
    monkeypatch.setattr(reproduction, "tables", lambda metrics: "new metrics")

    def fail(*args):
        raise OSError(28, "No space left on device")

    real = os.replace

    def replace(src, dst):
        if Path(dst).name == "metrics.md":
            fail()
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError):
        reproduction.reproduce(["figB"], tmp_path)
    assert (tmp_path / "metrics.md").read_text() == "old metrics\n"
    assert (tmp_path / reproduction.INCOMPLETE).is_file()
