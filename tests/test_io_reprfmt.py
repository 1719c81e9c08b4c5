"""The fast CSV formatters (compiled, Arrow) give exactly the bytes of ``repr``, and of the
writers before them.

The oracle is Python's ``repr`` itself and a copy of the writers as they were
before the fast path (``_old_*`` below, from trajcsv.py at commit 8f84a8e).
"""

from __future__ import annotations

import io
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
from cli_helpers import run

pytest.importorskip("pyarrow")

from dmpctl.io import trajcsv  # noqa: E402
from dmpctl.io.reprfmt import repr_strings  # noqa: E402

# -- the writers before the fast path (the oracle) ---------------------------------------------


def _old_write_rows(stream, rows, prefix=None):
    r = repr
    if prefix is None:
        stream.write("".join(",".join(map(r, row)) + "\n" for row in rows.tolist()))
    else:
        stream.write(
            "".join(
                p + "," + ",".join(map(r, row)) + "\n"
                for p, row in zip(prefix, rows.tolist(), strict=True)
            )
        )


def _old_write_runs_csv(stream, batch, first_run):
    for k in range(batch.n_runs):
        rows = trajcsv.trajectory_columns(batch.t, batch.x[k], batch.v[k], batch.a[k])
        _old_write_rows(stream, rows, prefix=[str(first_run + k)] * rows.shape[0])


def _old_summary_rows(runs, first_run=0):
    parts = [runs.start, runs.goal, runs.duration, runs.final_error, runs.peak_vel]
    parts += [runs.peak_acc, *runs.extra.values()]
    cols = np.column_stack(parts)
    r = repr
    held = runs.within_limits.tolist()
    return "".join(
        f"{i}," + ",".join(map(r, row)) + ("," + ("true" if h else "false")) + "\n"
        for i, (row, h) in enumerate(zip(cols.tolist(), held, strict=True), start=first_run)
    )


@pytest.fixture(params=["fast", "repr"])
def path(request, monkeypatch):
    """Both paths of the writers: compiled (or Arrow) for every block, or repr for every block."""
    monkeypatch.setattr(trajcsv, "FAST_MIN_VALUES", 0 if request.param == "fast" else 2**62)
    return request.param


def hard_values(rng) -> np.ndarray:
    """Every kind of float: random bit patterns, both sides of each notation switch, ..."""
    bits = rng.integers(0, 2**64 - 1, size=200_000, dtype=np.uint64, endpoint=True)
    around = []
    for p in range(-325, 309):
        v = float(f"1e{p}")
        around += [v, np.nextafter(v, 0.0), np.nextafter(v, np.inf)]
    special = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 2.2250738585072014e-308, 0.1, 1 / 3]
    scaled = rng.normal(size=50_000) * 10.0 ** rng.integers(-12, 17, size=50_000)
    x = np.concatenate(
        [
            bits.view(np.float64),
            np.array(around),
            2.0 ** np.arange(-1074, 1024),
            np.arange(-3000.0, 3000.0),
            np.round(scaled, 3),
            scaled,
            special,
        ]
    )
    return np.concatenate([x, -x])


def test_repr_strings_is_repr():
    x = hard_values(np.random.default_rng(11))
    got = repr_strings(x).to_pylist()
    want = [repr(v) for v in x.tolist()]
    bad = [(g, w) for g, w in zip(got, want, strict=True) if g != w]
    assert bad == [] and len(got) > 400_000


def test_compiled_rows_are_repr():
    from dmpctl.io.shortest import csv_rows

    x = hard_values(np.random.default_rng(12))
    got = csv_rows(x.reshape(-1, 1)).decode("ascii").split("\n")
    want = [repr(v) for v in x.tolist()]
    assert got[-1] == ""  # every line ends with a newline
    bad = [(g, w) for g, w in zip(got[:-1], want, strict=True) if g != w]
    assert bad == [] and len(want) > 400_000


def test_compiled_rows_put_the_integers_first():
    from dmpctl.io.shortest import csv_rows

    first = np.array([0, -7, 2**63 - 1, -(2**63) + 1, 10**8, 99999999])
    rows = np.array([[0.5, -1e-05], [1e16, -0.0], [np.nan, -np.inf], [5e-324, 1.0]] * 3)[:6]
    want = "".join(
        f"{i},{a!r},{b!r}\n" for i, (a, b) in zip(first.tolist(), rows.tolist(), strict=True)
    )
    assert csv_rows(rows, first).decode("ascii") == want
    assert csv_rows(np.empty((0, 3))) == b""
    with pytest.raises(ValueError, match=r"first: \(2,\) for 6 rows"):
        csv_rows(rows, first[:2])


def test_a_file_gets_the_rows_after_its_text(tmp_path, monkeypatch):
    # write_block writes to the file's binary buffer: what the text layer held comes first
    monkeypatch.setattr(trajcsv, "BLOCK_ROWS", 7)  # several blocks
    rows = np.random.default_rng(2).normal(size=(30, 3))
    with open(tmp_path / "r.csv", "w") as fh:
        fh.write("a,b,c\n")
        trajcsv.write_block(fh, rows, np.arange(30))
        fh.write("end\n")
    old = io.StringIO()
    _old_write_rows(old, rows, prefix=[str(i) for i in range(30)])
    assert (tmp_path / "r.csv").read_text() == "a,b,c\n" + old.getvalue() + "end\n"


def _batch(t, x, v, a):
    return SimpleNamespace(t=t, x=x, v=v, a=a, n_runs=x.shape[0])


@pytest.fixture(scope="module")
def arm_batch():
    """64 rollouts of the shipped 7-D reach (401 steps), the first joint's goal swept."""
    from cli_helpers import REPO

    from dmpctl.catalog import load_primitive
    from dmpctl.core.primitive import BatchRequest
    from dmpctl.storage import Library

    prim = load_primitive(Library(REPO / "library" / "primitives.h5"), "arm_reach")
    goals = np.tile(prim.goal, (64, 1))
    goals[:, 0] += np.linspace(-0.5, 0.5, 64)
    goals[::2, 3] -= 0.2  # half the runs move joint 4 too
    return prim.rollout_batch(BatchRequest(goals=goals)).traj


def test_long_csv_is_the_old_bytes(path, arm_batch):
    rng = np.random.default_rng(3)
    odd = hard_values(rng)[: 3 * 50 * 4].reshape(3, 50, 4)  # NaN, inf, -0.0, 1e-05 ...
    t = np.linspace(0.0, 1.0, 50)
    batches = [arm_batch, _batch(t, odd, odd[::-1], -odd), _batch(t, odd[:1], odd[:1], odd[:1])]
    for batch in batches:
        new, old = io.StringIO(), io.StringIO()
        trajcsv.write_runs_csv(new, batch, 12345)
        _old_write_runs_csv(old, batch, 12345)
        assert new.getvalue() == old.getvalue()
    rows = odd.reshape(-1, 4)
    new, old = io.StringIO(), io.StringIO()
    trajcsv.write_rows(new, rows, prefix=[f"p{i}" for i in range(rows.shape[0])])
    _old_write_rows(old, rows, prefix=[f"p{i}" for i in range(rows.shape[0])])
    assert new.getvalue() == old.getvalue()


def test_summary_rows_are_the_old_bytes(path):
    from dmpctl.jobs.summary import empty_runs

    rng = np.random.default_rng(5)
    runs = empty_runs(300, 3)
    values = hard_values(rng)
    for k, arr in enumerate([runs.start, runs.goal, runs.peak_vel, runs.peak_acc]):
        arr[:] = values[k * 900 : (k + 1) * 900].reshape(300, 3)
    runs.duration[:] = rng.uniform(0.5, 3, 300)
    runs.final_error[:] = values[5000:5300]
    runs.within_limits[:] = rng.integers(0, 2, 300).astype(bool)
    runs.extra["min_clearance"] = values[6000:6300]
    assert trajcsv.summary_rows(runs, 7) == _old_summary_rows(runs, 7)


def test_generalize_csv_is_the_old_formatting_of_the_h5_arrays(library, tmp_path, monkeypatch):
    # the command's long CSV (compiled) against the old writer fed the HDF5 output's arrays
    monkeypatch.setattr(trajcsv, "FAST_MIN_VALUES", 0)
    args = ["generalize", "--library", library, "s_1", "--goal-grid", "x=-0.1:0.3:9"]
    args += ["--durations", "1,2.5"]
    assert run(*args, "-o", tmp_path / "r.csv").exit_code == 0
    assert run(*args, "-o", tmp_path / "r.h5").exit_code == 0
    old = io.StringIO()
    with h5py.File(tmp_path / "r.h5") as f:
        names = ["x", "y"]
        old.write(",".join(["run", *trajcsv.trajectory_header(names)]) + "\n")
        for k in range(f["n_steps"].shape[0]):
            n = f["n_steps"][k]
            rows = trajcsv.trajectory_columns(
                f["t"][k, :n], f["x"][k, :n], f["v"][k, :n], f["a"][k, :n]
            )
            _old_write_rows(old, rows, prefix=[str(k)] * n)
    assert (tmp_path / "r.csv").read_text() == old.getvalue()
