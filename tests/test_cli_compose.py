"""``dmpctl compose`` and ``dmpctl learn --segment`` through the CLI, and examples/Makefile."""

import csv
import io
import json
import os
import shutil
import subprocess

import numpy as np
import pytest
from cli_helpers import REPO, SAMPLES, run

POUR = SAMPLES / "pour.csv"
NAMES = [f"panda_joint{i}" for i in range(1, 8)]
POUR_RMSE = 5e-4  # stated reproduction error (rad); measured 2.4e-4


def read_csv_text(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array(rows[1:], dtype=float)


def demo_positions():
    rows = [r for r in csv.reader(POUR.open()) if r and not r[0].startswith("#")]
    return np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def pour_lib(tmp_path_factory):
    """A library holding pour.1 ... pour.6 and the task pour (do not modify it)."""
    lib = tmp_path_factory.mktemp("pour") / "lib.h5"
    r = run("learn", "--library", lib, POUR, "--segment", "auto", "--name", "pour")
    assert r.exit_code == 0, r.stderr
    return lib


@pytest.fixture
def lib(pour_lib, tmp_path):
    dst = tmp_path / "lib.h5"
    shutil.copy(pour_lib, dst)
    return dst


NEW_CUP = (REPO / "examples" / "pour_new_cup.toml").read_text()


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


# -- learn --segment ---------------------------------------------------------------


def test_learn_segment_stores_primitives_and_task_in_one_write(tmp_path, monkeypatch):
    from dmpctl.storage import Library
    from dmpctl.storage.library import Library as LibraryClass

    writes = []
    original = LibraryClass.transaction

    def counting(self):
        writes.append(self.path)
        return original(self)

    monkeypatch.setattr(LibraryClass, "transaction", counting)
    path = tmp_path / "lib.h5"
    r = run("learn", "--library", path, POUR, "--segment", "auto", "--name", "pour", "--json")
    assert r.exit_code == 0, r.stderr
    assert len(writes) == 1
    out = json.loads(r.stdout)
    assert [s["name"] for s in out["stored"]] == [f"pour.{k}" for k in range(1, 7)]
    task = out["task"]
    assert task["name"] == "pour" and task["n_steps"] == 6
    assert task["duration"] == pytest.approx(10.0)
    assert task["rmse"] < POUR_RMSE
    lib = Library(path)
    rec = lib.get("pour", namespace="tasks")
    assert rec.kind == "task"
    assert rec.data["primitives"] == tuple(f"pour.{k}" for k in range(1, 7))
    assert rec.meta["fit"]["rmse"] == task["rmse"]
    meta = lib.get("pour.4").meta
    assert meta["segment"]["task"] == "pour" and meta["segment"]["index"] == 4
    assert meta["provenance"]["options"]["segment"] == "auto"
    summary = lib.summary("pour", namespace="tasks")
    assert summary["n_steps"] == 6 and summary["n_dims"] == 7
    assert summary["duration"] == pytest.approx(10.0)


def test_learn_segment_text_output(tmp_path):
    r = run("learn", "--library", tmp_path / "l.h5", POUR, "--segment", "auto", "--name", "p")
    assert r.exit_code == 0, r.stderr
    assert r.stdout == ""  # messages go to stderr
    warning, *lines = r.stderr.splitlines()
    assert warning == (
        f"Warning: {POUR}: dimension 'panda_joint5' is constant (0); is it meant to be "
        "learned? (--columns NAME,... selects the dimensions)"
    )
    assert len(lines) == 7 and lines[0].startswith("stored p.1: discrete, 7 dims")
    assert lines[-1].startswith("stored task p: 6 steps, 10.000 s, reproduces the demonstration")


def test_learn_segment_at_times(tmp_path):
    path = tmp_path / "lib.h5"
    r = run("learn", "--library", path, POUR, "--segment", "at=2.3,4.75", "--name", "p3", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert [s["duration"] for s in out["stored"]] == pytest.approx([2.3, 2.45, 5.25])
    assert out["task"]["segmentation"]["holds"] == [0.0, 0.0, 0.0]
    r = run("compose", "--library", path, "p3", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["duration"] == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--segment", "auto", "--each"], "Error: --segment needs --name NAME, not --each"),
        (["--segment", "sometimes", "--name", "p"], "Error: --segment must be 'auto' or "),
        (["--segment", "auto", "--name", "p", "--rest-speed", "2"], "Error: --rest-speed must"),
    ],
)
def test_learn_segment_usage_errors(tmp_path, args, message):
    r = run("learn", "--library", tmp_path / "l.h5", POUR, *args)
    # pour.csv's joint 5 does not move: read before --rest-speed is checked, it is warned about
    assert r.exit_code == 2 and r.stderr.splitlines()[-1].startswith(message)
    assert not (tmp_path / "l.h5").exists()


def test_learn_segment_needs_one_demonstration(tmp_path):
    demo = SAMPLES / "arm_reach_place.csv"  # three demos in one file
    r = run("learn", "--library", tmp_path / "l.h5", demo, "--segment", "auto", "--name", "p")
    assert r.exit_code == 2
    assert r.stderr == f"Error: --segment cuts one demonstration, but {demo} hold 3\n"


# -- compose -----------------------------------------------------------------------


def test_composing_the_stored_task_reproduces_the_demonstration(pour_lib, tmp_path):
    out = tmp_path / "pour.csv"
    r = run("compose", "--library", pour_lib, "pour", "-o", out)
    assert r.exit_code == 0, r.stderr
    assert r.stdout == "" and r.stderr.startswith("composed pour: 6 steps, 10.000 s")
    header, data = read_csv_text(out.read_text())
    assert header[:4] == ["t", "panda_joint1", "panda_joint1_vel", "panda_joint1_acc"]
    demo = demo_positions()
    assert data.shape == (1001, 22)
    np.testing.assert_allclose(data[:, 0], demo[:, 0], atol=1e-9)
    err = data[:, 1::3] - demo[:, 1:]
    assert np.sqrt(np.mean(err**2)) < POUR_RMSE


def test_compose_json_summary_reports_boundary_jumps(pour_lib):
    r = run("compose", "--library", pour_lib, "pour", "--json")
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["task"] == "pour" and s["n_steps"] == 1001 and s["dt"] == pytest.approx(0.01)
    assert [b["after_step"] for b in s["boundaries"]] == [1, 2, 3, 4, 5]
    for b in s["boundaries"]:
        assert b["jump_pos"] == 0 and b["jump_vel"] < 1e-12 and b["blend"] == 0
    assert s["max_jump"]["acceleration"] > 0  # no blending: the acceleration jumps
    assert set(s["peak_vel"]) == set(NAMES)


def test_task_file_with_blending_is_continuous(pour_lib, tmp_path):
    task = write(tmp_path, "cup.toml", NEW_CUP)
    r = run("compose", "--library", pour_lib, task, "--json")
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["task"] == "pour_new_cup" and s["blend"] == pytest.approx(0.15, abs=0.01)
    assert s["max_jump"] == {"position": 0.0, "velocity": 0.0, "acceleration": 0.0}
    steps = s["steps"]
    assert steps[2]["goal"]["panda_joint1"] == -0.25  # lift toward the new cup
    assert steps[3]["goal"]["panda_joint1"] == -0.25 and steps[3]["goal"]["panda_joint7"] == 2.6
    assert steps[3]["duration"] == pytest.approx(1.2 * 1.38, abs=0.02)
    r = run("compose", "--library", pour_lib, task)  # CSV on stdout
    assert r.exit_code == 0
    _, data = read_csv_text(r.stdout)
    x, v = data[:, 1::3], data[:, 2::3]
    t = data[:, 0]
    fd = (x[2:] - x[:-2]) / (t[2:, None] - t[:-2, None])
    assert np.abs(fd - v[1:-1]).max() < 0.05  # no jump anywhere (a jump J shows as J / 2 dt)


def test_save_inspect_and_compose_by_name_round_trip(lib, tmp_path):
    task = write(tmp_path, "cup.toml", NEW_CUP)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    r = run("compose", "--library", lib, task, "-o", a, "--save", "cup", "--tag", "demo")
    assert r.exit_code == 0, r.stderr
    assert "stored task cup: 6 steps, 9.920 s" in r.stderr  # on the 0.01 s grid
    # the listing shows it
    r = run("inspect", "--library", lib)
    assert r.exit_code == 0
    row = next(line for line in r.stdout.splitlines() if line.startswith("cup "))
    assert row.split()[:4] == ["cup", "6", "7", "9.920"] and "demo" in row
    assert "pour.1,pour.2" in row
    # one task in full
    r = run("inspect", "--library", lib, "cup")
    assert r.exit_code == 0, r.stderr
    assert "step 3:         pour.3; goal absolute panda_joint1=-0.25; tau 1.5" in r.stdout
    assert (
        "step 4:         pour.4; goal absolute panda_joint1=-0.25, panda_joint7=2.6; tau 1.2"
        in (r.stdout)
    )
    assert f"source:         {task} sha256=" in r.stdout
    r = run("inspect", "--library", lib, "cup", "--json")
    info = json.loads(r.stdout)
    assert info["kind"] == "task" and info["n_steps"] == 6 and info["blend"] == 0.15
    assert info["missing"] == [] and info["tags"] == ["demo"]
    assert info["steps"][3] == {
        "primitive": "pour.4",
        "goal": {"mode": "absolute", "values": {"panda_joint1": -0.25, "panda_joint7": 2.6}},
        "tau": 1.2,
        "hold": 0.5,
        "wait": 0.0,
    }
    # composing by name gives the same bytes
    r = run("compose", "--library", lib, "cup", "-o", b)
    assert r.exit_code == 0, r.stderr
    assert a.read_bytes() == b.read_bytes()
    # saving again needs --replace (checked before anything is written)
    c = tmp_path / "c.csv"
    r = run("compose", "--library", lib, task, "-o", c, "--save", "cup")
    assert r.exit_code == 1 and not c.exists()
    assert (
        r.stderr == f"Error: task 'cup' already exists in {lib} (use --replace to overwrite it)\n"
    )
    assert run("compose", "--library", lib, task, "--save", "cup", "--replace").exit_code == 0


def test_task_from_stdin(pour_lib):
    r = run("compose", "--library", pour_lib, "-", "--json", input=NEW_CUP)
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["task"] == "pour_new_cup"


def test_mcap_and_rrd_outputs(pour_lib, tmp_path):
    from dmpctl.io import read_demos
    from dmpctl.viz.rerun_log import read_rrd_summary

    mc, rrd = tmp_path / "pour.mcap", tmp_path / "pour.rrd"
    r = run("compose", "--library", pour_lib, "pour", "-o", mc, "--rrd", rrd, "--demo", POUR)
    assert r.exit_code == 0, r.stderr
    demo = read_demos(mc)[0]
    assert demo.names == tuple(NAMES) and demo.n_steps == 1001
    summary = read_rrd_summary(rrd)
    assert any("pour" in k for k in summary) and any("demo" in k for k in summary)


def test_a_task_with_a_missing_primitive(lib, tmp_path):
    task = write(
        tmp_path, "t.toml", '[[step]]\nprimitive = "pour.1"\n[[step]]\nprimitive = "pour.9"\n'
    )
    before = lib.read_bytes()
    r = run("compose", "--library", lib, task, "--save", "t")
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {task}: step 2: no primitive named 'pour.9' in {lib} (did you mean 'pour.6', "
        "'pour.5' or 'pour.4'?)\n"
    )
    assert lib.read_bytes() == before


def test_malformed_toml_gives_line_and_column(lib, tmp_path):
    task = write(tmp_path, "bad.toml", '[[step]]\nprimitive = "pour.1"\nhold = = 1\n')
    r = run("compose", "--library", lib, task)
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr == f"Error: {task}: invalid TOML: Invalid value (at line 3, column 8)\n"


def test_empty_task(lib, tmp_path):
    task = write(tmp_path, "empty.toml", '[task]\nname = "nothing"\n')
    r = run("compose", "--library", lib, task)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {task}: the task has no steps (add a [[step]] table for each step)\n"
    )


def test_dimension_mismatch_between_steps(lib, tmp_path):
    r = run("learn", "--library", lib, SAMPLES / "strokes" / "s_1.csv", "--name", "s_1")
    assert r.exit_code == 0, r.stderr
    task = write(
        tmp_path, "t.toml", '[[step]]\nprimitive = "pour.1"\n[[step]]\nprimitive = "s_1"\n'
    )
    r = run("compose", "--library", lib, task)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {task}: step 2: primitive 's_1' has dimensions x, y, but step 1 ('pour.1') has "
        f"{', '.join(NAMES)}: consecutive steps must share dimension names\n"
    )


def test_unknown_stored_task_and_bad_names(lib):
    r = run("compose", "--library", lib, "poru")
    assert r.exit_code == 1
    assert r.stderr == f"Error: no task named 'poru' in {lib} (did you mean 'pour'?)\n"
    r = run("compose", "--library", lib, "pour", "--save", "a/b")
    assert r.exit_code == 2 and r.stderr.startswith("Error: invalid name 'a/b'")


def test_rm_and_mv_of_a_used_primitive_and_a_broken_task(lib):
    before = lib.read_bytes()
    r = run("rm", "--library", lib, "pour.3")
    assert r.exit_code == 2
    assert r.stderr == (
        "Error: 'pour.3' is used by task 'pour': remove the task first, or use --force\n"
    )
    r = run("mv", "--library", lib, "pour.3", "lift")
    assert r.exit_code == 2 and "renaming it would break the task" in r.stderr
    assert lib.read_bytes() == before
    assert run("rm", "--library", lib, "pour.3", "--force").exit_code == 0
    r = run("compose", "--library", lib, "pour")
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr == (
        "Error: task 'pour' cannot run: step 3 uses primitive 'pour.3', which is no longer in "
        f"{lib} (removed or renamed since the task was saved)\n"
    )
    r = run("inspect", "--library", lib, "pour", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["missing"] == ["pour.3"]
    r = run("inspect", "--library", lib, "pour")
    assert "missing:        pour.3 (not in the library: the task cannot run)" in r.stdout


def test_a_replaced_primitive_with_other_dimensions_is_refused(lib):
    r = run(
        "learn", "--library", lib, SAMPLES / "strokes" / "s_1.csv", "--name", "pour.2", "--replace"
    )
    assert r.exit_code == 0, r.stderr
    r = run("compose", "--library", lib, "pour")
    assert r.exit_code == 1
    assert r.stderr == (
        "Error: task 'pour' cannot run: primitive 'pour.2' (step 2) now has dimensions x, y, but "
        f"the task was saved for {', '.join(NAMES)}\n"
    )


def test_inspect_task_flag_and_plot(lib, tmp_path):
    png = tmp_path / "pour.png"
    r = run("inspect", "--library", lib, "pour", "--task", "--plot", png, "--demo", POUR)
    assert r.exit_code == 0, r.stderr
    assert png.stat().st_size > 1000


# -- examples/Makefile ---------------------------------------------------------------


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
@pytest.mark.skipif(shutil.which("dmpctl") is None, reason="the dmpctl script is not installed")
def test_examples_makefile_builds_and_rebuilds_only_what_changed(tmp_path):
    ex = tmp_path / "examples"
    ex.mkdir()
    for name in ("Makefile", "pour_new_cup.toml"):
        shutil.copy(REPO / "examples" / name, ex / name)
    env = {**os.environ, "DMPCTL_LIBRARY": str(tmp_path / "unused.h5")}
    make = ["make", "-C", str(ex), f"SAMPLES={SAMPLES}"]
    r = subprocess.run(make, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    out = ex / "out"
    for name in ("primitives.h5", "pour.csv", "pour_new_cup.csv", "pour_new_cup.json"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "tilt_new_cup.csv").exists() and (out / "pour_new_cup.rrd").exists()
    s = json.loads((out / "pour_new_cup.json").read_text())
    assert s["max_jump"] == {"position": 0.0, "velocity": 0.0, "acceleration": 0.0}
    learned = json.loads((out / "learn.json").read_text())
    assert learned["task"]["rmse"] < POUR_RMSE
    # nothing to do the second time
    assert subprocess.run([*make, "-q"], env=env).returncode == 0
    # a changed task file redoes only what depends on it
    lib_mtime = (out / "primitives.h5").stat().st_mtime_ns
    pour_mtime = (out / "pour.csv").stat().st_mtime_ns
    newest = max(p.stat().st_mtime_ns for p in out.iterdir()) + 1_000_000  # still in the past
    os.utime(ex / "pour_new_cup.toml", ns=(newest, newest))
    assert subprocess.run([*make, "-q"], env=env).returncode == 1
    r = subprocess.run(make, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "dmpctl learn" not in r.stdout and "pour_new_cup.toml --rrd" in r.stdout
    assert (out / "primitives.h5").stat().st_mtime_ns == lib_mtime
    assert (out / "pour.csv").stat().st_mtime_ns == pour_mtime
    assert subprocess.run([*make, "-q"], env=env).returncode == 0


def test_the_wipe_example_mixes_kinds_on_the_shipped_library(tmp_path):
    """examples/wipe_table.toml: a discrete approach, a rhythmic wipe, a discrete retreat."""
    lib = tmp_path / "primitives.h5"
    shutil.copy(REPO / "library" / "primitives.h5", lib)
    example = REPO / "examples" / "wipe_table.toml"
    r = run("compose", "--library", lib, example, "--json")
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["task"] == "wipe_table" and [st["primitive"] for st in s["steps"]] == [
        "s_1",
        "wiping",
        "o_1",
    ]
    assert s["max_jump"] == {"position": 0.0, "velocity": 0.0, "acceleration": 0.0}
    approach, wipe, retreat = s["steps"]
    assert wipe["duration"] == pytest.approx(3 * 1.25 * 1.1, rel=1e-6)
    assert wipe["goal"] is None and wipe["period"] == pytest.approx(1.375, rel=1e-6)
    # no anchor given: the wipe's anchor followed the approach to (0.6, 0.05)
    assert abs(wipe["anchor"]["x"] - 0.6) < 0.02 and abs(wipe["anchor"]["y"] - 0.05) < 0.01
    assert approach["final_error"] < 1e-3 and retreat["final_error"] < 1e-3
    assert s["goal"] == {"x": 0.0, "y": 0.0} and s["final_error"] < 1e-3
    out = tmp_path / "wipe.csv"
    r = run(
        "compose",
        "--library",
        lib,
        example,
        "-o",
        out,
        "--save",
        "wipe",
        "--rrd",
        tmp_path / "w.rrd",
    )
    assert r.exit_code == 0, r.stderr
    header, data = read_csv_text(out.read_text())
    assert header == ["t", "x", "x_vel", "x_acc", "y", "y_vel", "y_acc"]
    t, x, v = data[:, 0], data[:, 1::3], data[:, 2::3]
    fd = (x[2:] - x[:-2]) / (t[2:, None] - t[:-2, None])
    assert np.abs(fd - v[1:-1]).max() < 0.05  # no jump anywhere (a jump J shows as J / 2 dt)
    again = tmp_path / "again.csv"
    assert run("compose", "--library", lib, "wipe", "-o", again).exit_code == 0
    assert again.read_bytes() == out.read_bytes()  # the stored task keeps its kind options
    r = run("inspect", "--library", lib, "wipe", "--json")
    assert json.loads(r.stdout)["steps"][1]["options"] == {"cycles": 3.0, "amplitude": 0.8}


def test_stdout_is_for_one_output(pour_lib):
    r = run("compose", "--library", pour_lib, "pour", "-o", "-", "--json")
    assert r.exit_code == 2
    assert r.stderr == "Error: -o - and --json cannot both write to stdout\n"
    r = run("compose", "--library", pour_lib, "pour", "-o", "x.txt")
    assert r.exit_code == 2 and r.stderr == "Error: x.txt: output must be .csv, .mcap or .yaml\n"
