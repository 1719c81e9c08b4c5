"""``generalize`` to Parquet: one file, or a folder of parts, read back by pyarrow and pandas.

The Parquet outputs are checked against the CSV outputs (parsed by pandas, whose
parser is not dmpctl's) and the HDF5 arrays (read by h5py), value for value.
"""

from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pandas as pd
import pytest
from cli_helpers import SAMPLES, run

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
ds = pytest.importorskip("pyarrow.dataset")

from dmpctl.io.parquet import MANIFEST, METADATA_KEY, ROW_GROUP_ROWS  # noqa: E402
from dmpctl.storage import Library  # noqa: E402

GRID = ["--goal-grid", "x=-0.1:0.3:13", "--durations", "1,2", "--max-acc", "3", "--fit-limits"]


def generalize(library, *args):
    return run("generalize", "--library", library, *args)


def leftovers(folder) -> list[str]:
    """Hidden entries (staging folders, temporary files) left in ``folder``."""
    return sorted(e for e in os.listdir(folder) if e.startswith("."))


@pytest.fixture
def outputs(library, tmp_path):
    """s_1 over 26 runs: CSV, HDF5, Parquet file and Parquet folder, long format and summary."""
    out = {
        "csv": tmp_path / "runs.csv",
        "h5": tmp_path / "runs.h5",
        "pq": tmp_path / "runs.parquet",
        "dir": tmp_path / "runs",
        "s_csv": tmp_path / "s.csv",
        "s_pq": tmp_path / "s.parquet",
        "s_dir": tmp_path / "s",
    }
    for o, s in (("csv", "s_csv"), ("pq", "s_pq")):
        r = generalize(library, "s_1", *GRID, "-o", out[o], "--summary", out[s])
        assert r.exit_code == 0, r.stderr
    r = generalize(library, "s_1", *GRID, "-o", out["h5"])
    assert r.exit_code == 0, r.stderr
    r = generalize(library, "s_1", *GRID, "-o", f"{out['dir']}/", "--summary", f"{out['s_dir']}/")
    assert r.exit_code == 0, r.stderr
    r = generalize(library, "s_1", *GRID, "--chunk-size", "5", "-o", tmp_path / "chunked")
    assert r.exit_code == 2  # not a folder yet and no slash: a file of no known type
    assert r.stderr.endswith("chunked: output must be .csv, .h5 or .parquet\n")
    r = generalize(library, "s_1", *GRID, "--chunk-size", "5", "-o", f"{tmp_path / 'chunked'}/")
    assert r.exit_code == 0, r.stderr
    out["chunked"] = tmp_path / "chunked"
    assert leftovers(tmp_path) == []
    return out


def test_long_format_equals_csv_and_h5(outputs, library):
    table = pq.read_table(outputs["pq"])
    header = outputs["csv"].read_text().splitlines()[0].split(",")
    assert table.column_names == header
    assert table.schema.field("run").type == pa.int64()
    assert all(table.schema.field(c).type == pa.float64() for c in header[1:])
    from_csv = pd.read_csv(outputs["csv"], float_precision="round_trip")
    from_pq = pd.read_parquet(outputs["pq"])  # pandas' reader
    assert len(from_pq) == len(from_csv) > 0
    pd.testing.assert_frame_equal(from_pq, from_csv, check_exact=True)
    with h5py.File(outputs["h5"]) as f:
        n_steps, t, x, v, a = (f[k][()] for k in ("n_steps", "t", "x", "v", "a"))
    for run_ in (0, 7, 25):  # runs of both durations, fitted to the limit
        rows = from_pq[from_pq.run == run_]
        n = n_steps[run_]
        np.testing.assert_array_equal(rows["t"], t[run_, :n])
        np.testing.assert_array_equal(rows[["x", "y"]], x[run_, :n])
        np.testing.assert_array_equal(rows[["x_vel", "y_vel"]], v[run_, :n])
        np.testing.assert_array_equal(rows[["x_acc", "y_acc"]], a[run_, :n])


def test_summary_equals_csv(outputs):
    from_csv = pd.read_csv(outputs["s_csv"], float_precision="round_trip")
    from_pq = pd.read_parquet(outputs["s_pq"])
    assert len(from_pq) == 26
    assert from_pq["within_limits"].dtype == bool and from_pq["run"].dtype == np.int64
    pd.testing.assert_frame_equal(from_pq, from_csv, check_exact=True)


def test_metadata_names_the_primitive_and_its_parameters(outputs, library):
    stored = Library(library).get("s_1")
    for key in ("pq", "s_pq"):
        meta = json.loads(pq.read_schema(outputs[key]).metadata[METADATA_KEY.encode()])
        assert meta["format"] == {"pq": "dmpctl-runs", "s_pq": "dmpctl-summary"}[key]
        assert meta["version"] == 1
        assert (meta["primitive"], meta["kind"]) == ("s_1", "discrete")
        assert meta["names"] == meta["point_names"] == ["x", "y"]
        params = meta["parameters"]
        np.testing.assert_array_equal(np.asarray(params["weights"]), stored.data["weights"])
        assert params["K"] == stored.data["K"]


@pytest.mark.parametrize("table", ["dir", "s_dir", "chunked"])
def test_folder_reads_back_as_the_single_file(outputs, table):
    single = pq.read_table(outputs["s_pq" if table == "s_dir" else "pq"])
    folder = outputs[table]
    assert ds.dataset(folder, format="parquet").to_table().equals(single)
    manifest = json.loads((folder / MANIFEST).read_text())
    parts = manifest["parts"]
    names = sorted(p for p in os.listdir(folder) if p != MANIFEST)
    assert [p["path"] for p in parts] == names
    assert names[0] == "part-00000.parquet"
    assert manifest["rows"] == single.num_rows == sum(p["rows"] for p in parts)
    assert manifest["runs"] == 26
    assert [p["first_run"] for p in parts] == sorted(p["first_run"] for p in parts)
    for p in parts:
        assert pq.read_metadata(folder / p["path"]).num_rows == p["rows"]
        assert os.path.getsize(folder / p["path"]) == p["bytes"]
    if table == "chunked":
        assert len(parts) == 6 and [p["runs"] for p in parts] == [5] * 5 + [1]
    assert oct(os.stat(folder).st_mode & 0o777) == oct(0o777 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_row_groups_do_not_depend_on_the_cut(library, tmp_path):
    # the client's file holds rows in groups of ROW_GROUP_ROWS whatever the parts
    args = ["arm_reach", "--goal-grid", "panda_joint1=-0.5:0.5:700"]
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    assert generalize(library, *args, "-o", a).exit_code == 0
    assert generalize(library, *args, "-o", b, "--chunk-size", "37").exit_code == 0
    meta = pq.read_metadata(a)
    assert meta.num_rows > ROW_GROUP_ROWS
    sizes = [meta.row_group(i).num_rows for i in range(meta.num_row_groups)]
    assert sizes[:-1] == [ROW_GROUP_ROWS] * (len(sizes) - 1)
    assert a.read_bytes() == b.read_bytes()


def test_broken_limit_leaves_no_folder_no_parts(library, tmp_path):
    out = tmp_path / "runs"
    args = ["s_1", "--goal-grid", "x=-0.1:0.3:13", "--max-acc", "2", "--chunk-size", "3"]
    r = generalize(library, *args, "-o", f"{out}/", "--summary", tmp_path / "s.parquet")
    assert r.exit_code == 3
    assert r.stderr.startswith("Error: 7 of 13 runs break a limit")
    assert sorted(os.listdir(tmp_path)) == ["lib.h5"]  # no folder, no staging, no summary


def test_replaces_an_old_output_folder_only(library, tmp_path):
    out = tmp_path / "runs"
    args = ["s_1", "--goal-grid", "x=-0.1:0.3:13", "--chunk-size", "3"]
    assert generalize(library, *args, "-o", f"{out}/").exit_code == 0
    assert len(os.listdir(out)) == 6  # 5 parts and the manifest
    r = generalize(library, "s_1", "--goal-grid", "x=-0.1:0.3:4", "-o", out)  # existing: a folder
    assert r.exit_code == 0, r.stderr
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["runs"] == 4  # and no part of the old output is left
    assert sorted(os.listdir(out)) == sorted([MANIFEST] + [p["path"] for p in manifest["parts"]])
    assert ds.dataset(out).to_table().column("run").unique().to_pylist() == [0, 1, 2, 3]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    r = generalize(library, *args, "-o", f"{mine}/")
    assert r.exit_code == 2
    assert r.stderr == (
        f"Error: {mine}/: folder holds files other than a dmpctl output's parts and manifest; "
        "name a new or empty folder\n"
    )
    assert os.listdir(mine) == ["notes.txt"]
    assert leftovers(tmp_path) == []


def test_a_file_is_not_an_output_folder(library, tmp_path):
    (tmp_path / "afile").write_text("mine")
    r = generalize(library, "s_1", "--goal-grid", "x=-0.1:0.3:4", "-o", f"{tmp_path / 'afile'}/")
    assert r.exit_code == 2
    assert r.stderr == f"Error: {tmp_path / 'afile'}/: names a folder output but is a file\n"
    assert (tmp_path / "afile").read_text() == "mine" and leftovers(tmp_path) == []


def test_input_inside_the_output_folder_is_refused(library, tmp_path):
    out = tmp_path / "runs"
    out.mkdir()
    r = generalize(library, "s_1", "--goals", out / "goals.csv", "-o", f"{out}/")
    assert r.exit_code == 2
    assert r.stderr == f"Error: {out}/: -o would replace the --goals file this command reads\n"


@pytest.fixture(scope="module")
def pose_library(tmp_path_factory):
    lib = tmp_path_factory.mktemp("pose") / "k.h5"
    r = run("learn", "--library", lib, SAMPLES / "ee_pose_ros2.mcap", "--name", "pose")
    assert r.exit_code == 0, r.stderr
    return lib


def test_a_pose_summary_keeps_its_own_columns(pose_library, tmp_path):
    args = ["pose", "--goal-grid", "z=0.2:0.3:5", "--goal-quat", "0,1,0,0"]
    assert generalize(pose_library, *args, "--summary", tmp_path / "s.csv").exit_code == 0
    assert generalize(pose_library, *args, "--summary", tmp_path / "s.parquet").exit_code == 0
    from_csv = pd.read_csv(tmp_path / "s.csv", float_precision="round_trip")
    from_pq = pd.read_parquet(tmp_path / "s.parquet")
    assert "final_angle_error" in from_pq.columns
    pd.testing.assert_frame_equal(from_pq, from_csv, check_exact=True)
    meta = json.loads(pq.read_schema(tmp_path / "s.parquet").metadata[b"dmpctl"])
    assert meta["kind"] == "cartesian" and meta["point_names"] == ["x", "y", "z"]


def test_only_the_columns_that_shrink_are_compressed(tmp_path):
    # run, t and a column the same in every run shrink under snappy; random floats do not
    from dmpctl.io.parquet import TableSpec, open_table

    rng = np.random.default_rng(4)
    runs, steps = 300, 401
    same = np.sin(np.linspace(0, 3, steps))
    cols = {
        "run": np.repeat(np.arange(runs, dtype=np.int64), steps),
        "t": np.tile(np.linspace(0.0, 4.0, steps), runs),
        "x": np.tile(same, runs),
        "y": rng.normal(size=runs * steps),
    }
    spec = TableSpec.of("runs", list(cols), {"primitive": "p"})
    with open_table(str(tmp_path / "r.parquet"), spec) as w:
        for lo in range(0, runs * steps, 50_000):  # written in pieces, as parts arrive
            w.write(pa.table({k: v[lo : lo + 50_000] for k, v in cols.items()}, spec.schema()))
        w.close()
    meta = pq.read_metadata(tmp_path / "r.parquet")
    for g in range(meta.num_row_groups):
        codecs = [meta.row_group(g).column(j).compression for j in range(4)]
        assert codecs == ["SNAPPY", "SNAPPY", "SNAPPY", "UNCOMPRESSED"]
    back = pd.read_parquet(tmp_path / "r.parquet")
    pd.testing.assert_frame_equal(back, pd.DataFrame(cols), check_exact=True)


@pytest.mark.parametrize("ext", ["h5", "mcap", "rrd", "json"])
def test_a_summary_named_for_another_format_is_refused(library, tmp_path, ext):
    """Any other extension is CSV text (runs.txt), but not one of dmpctl's other formats."""
    path = tmp_path / f"runs.{ext}"
    r = generalize(library, "s_1", *GRID, "--summary", path)
    assert r.exit_code == 2
    assert r.stderr == f"Error: {path}: output must be .csv, .parquet or a folder/\n"
    assert not path.exists()
    r = generalize(library, "s_1", *GRID, "--summary", tmp_path / "runs.txt")
    assert r.exit_code == 0, r.stderr
    assert (tmp_path / "runs.txt").read_text().startswith("run,")
