"""``dmpctl inspect`` of run outputs: Parquet (file and folder), rollouts HDF5, ``.rrd``."""

from __future__ import annotations

import json

import pytest
from cli_helpers import run

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


def inspected(path) -> dict:
    r = run("inspect", path, "--json")
    assert r.exit_code == 0, r.stderr
    return json.loads(r.stdout)


def test_the_outputs_of_generalize_are_described_from_their_metadata(built_library, tmp_path):
    outs = {k: tmp_path / k for k in ("runs.parquet", "sums.parquet", "runs.h5", "parts")}
    grid = ("--goal-grid", "x=0:0.1:3", "--goal-grid", "y=0:0.1:2")
    for args in (
        ("-o", outs["runs.parquet"], "--summary", outs["sums.parquet"]),
        ("-o", outs["runs.h5"]),
        ("-o", f"{outs['parts']}/", "--chunk-size", "2", "--chunk", "2"),
    ):
        r = run("generalize", "s_1", *grid, *args, "--library", built_library)
        assert r.exit_code == 0, r.stderr
    samples = pq.read_table(outs["runs.parquet"]).num_rows
    runs = inspected(outs["runs.parquet"])
    assert (runs["table"], runs["rows"], runs["first_run"], runs["last_run"]) == (
        "dmpctl-runs", samples, 0, 5,
    )  # fmt: skip
    assert (runs["primitive"], runs["kind"], runs["names"]) == ("s_1", "discrete", ["x", "y"])
    assert runs["columns"][:2] == ["run: int64", "t: double"]
    sums = inspected(outs["sums.parquet"])
    assert (sums["table"], sums["rows"]) == ("dmpctl-summary", 6)
    assert "within_limits: bool" in sums["columns"]
    h5 = inspected(outs["runs.h5"])
    assert (h5["format"], h5["runs"], h5["primitive"]) == ("rollouts-h5", 6, "s_1")
    parts = inspected(outs["parts"])
    assert (parts["format"], parts["runs"], parts["rows"]) == ("parquet-parts", 6, samples)
    assert parts["parts"] >= 2


def test_a_parquet_file_of_another_writer(tmp_path):
    path = tmp_path / "other.parquet"
    table = pa.table({"run": pa.array([3, 3, 4], pa.int64()), "q": [0.0, 1.0, 2.0]})
    pq.write_table(table, path, row_group_size=2)
    info = inspected(path)
    assert info["table"] == "not written by dmpctl"
    assert (info["rows"], info["row_groups"], info["first_run"], info["last_run"]) == (3, 2, 3, 4)
    assert info["columns"] == ["run: int64", "q: double"]


def test_a_truncated_parquet_file_is_one_error_line(tmp_path):
    path = tmp_path / "cut.parquet"
    pq.write_table(pa.table({"q": [0.0, 1.0]}), path)
    path.write_bytes(path.read_bytes()[:40])
    r = run("inspect", path)
    assert r.exit_code == 1
    assert r.stderr.startswith(f"Error: {path}: unreadable Parquet file (")
    assert r.stderr.count("\n") == 1


def test_a_folder_whose_manifest_names_a_missing_part(built_library, tmp_path):
    out = tmp_path / "parts"
    r = run("generalize", "s_1", "--goal-grid", "x=0:0.1:4", "-o", f"{out}/",
            "--chunk-size", "2", "--chunk", "2", "--library", built_library)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    parts = sorted(out.glob("part-*.parquet"))
    parts[1].unlink()
    r = run("inspect", out)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {out}: 1 of the {len(parts)} parts its manifest names are missing "
        f"(first: {parts[1].name})\n"
    )


def test_a_rerun_recording_is_named_with_its_viewer(built_library, tmp_path):
    rrd = tmp_path / "s_1.rrd"
    assert run("rollout", "s_1", "--rrd", rrd, "--library", built_library).exit_code == 0
    info = inspected(rrd)
    assert (info["format"], info["viewer"]) == ("rrd", f"rerun {rrd}")


@pytest.mark.parametrize("names", ["not json", '["x"]'])
def test_a_malformed_rollouts_file_is_one_error_line(tmp_path, names):
    import h5py

    path = tmp_path / "fake.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "dmpctl-rollouts"
        f.attrs["names"] = names
        f.create_group("x")  # a group where the samples should be
    r = run("inspect", path)
    if names == "not json":
        assert r.exit_code == 1
        assert r.stderr.startswith(f"Error: {path}: unreadable rollouts file (JSONDecodeError: ")
        assert r.stderr.count("\n") == 1
    else:  # what can be read is described
        assert r.exit_code == 0, r.stderr
        assert "runs:" not in r.stdout and "datasets:       x" in r.stdout
