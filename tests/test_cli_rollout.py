import csv
import io
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import SAMPLES, run

NAMES = [f"panda_joint{i}" for i in range(1, 8)]


def read_csv_text(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array(rows[1:], dtype=float)


def test_rollout_csv_to_stdout_reaches_the_goal(built_library):
    r = run("rollout", "--library", built_library, "arm_reach", "--goal", "panda_joint1=0.3")
    assert r.exit_code == 0, r.stderr
    header, data = read_csv_text(r.stdout)
    assert header[:4] == ["t", "panda_joint1", "panda_joint1_vel", "panda_joint1_acc"]
    assert len(header) == 1 + 3 * 7
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(4.0)
    assert data[-1, 1] == pytest.approx(0.3, abs=1e-3)
    assert np.abs(data[-1, 2::3]).max() < 1e-2  # at rest at the end


def test_rollout_full_precision_and_deterministic(built_library):
    a = run("rollout", "--library", built_library, "s_1", "--goal", "0.01,0.02").stdout
    b = run("rollout", "--library", built_library, "s_1", "--goal", "0.01,0.02").stdout
    assert a == b
    _, data = read_csv_text(a)
    # repr round-trips: the text holds every bit
    assert any(len(c) > 12 for c in a.splitlines()[5].split(","))
    assert data.shape[1] == 7


def test_rollout_json_summary(built_library):
    r = run(
        "rollout",
        "--library",
        built_library,
        "arm_reach",
        "--json",
        "--duration",
        "2",
        "--dt",
        "0.005",
    )
    assert r.exit_code == 0
    s = json.loads(r.stdout)
    assert s["duration"] == pytest.approx(2.0) and s["n_steps"] == 401
    assert s["final_error"] < 1e-3
    assert set(s["peak_vel"]) == set(NAMES) and s["within_limits"] is True


def test_tau_scales_the_duration(built_library):
    slow = json.loads(
        run("rollout", "--library", built_library, "arm_reach", "--tau", "2", "--json").stdout
    )
    base = json.loads(run("rollout", "--library", built_library, "arm_reach", "--json").stdout)
    assert slow["duration"] == pytest.approx(2 * base["duration"])
    for n in NAMES:
        assert slow["peak_vel"][n] == pytest.approx(base["peak_vel"][n] / 2, rel=1e-3)


def test_rollout_to_files(built_library, tmp_path):
    out = tmp_path / "reach.csv"
    r = run("rollout", "--library", built_library, "arm_reach", "-o", out)
    assert r.exit_code == 0 and r.stdout == ""
    header, data = read_csv_text(out.read_text())
    assert data.shape == (401, 22)
    mc = tmp_path / "reach.mcap"
    r = run("rollout", "--library", built_library, "arm_reach", "-o", mc)
    assert r.exit_code == 0, r.stderr
    from dmpctl.io import read_demos

    demo = read_demos(mc)[0]
    assert demo.names == tuple(NAMES)
    np.testing.assert_allclose(demo.y, data[:, 1::3], atol=1e-12)
    np.testing.assert_allclose(demo.t, data[:, 0], atol=1e-9)


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["nope"], 1, "no primitive named 'nope'"),
        (["arm_reach", "--goal", "1,2"], 2, "--goal: expected 7 values"),
        (["arm_reach", "--goal", "elbow=1"], 2, "--goal: unknown dimension 'elbow'"),
        (["arm_reach", "--goal", "a,b"], 2, "--goal: 'a' is not a number"),
        (["arm_reach", "--duration", "-1"], 2, "--duration must be positive, got -1.0"),
        (
            ["arm_reach", "--duration", "1", "--dt", "2"],
            2,
            "dt (2 s) is longer than the duration (1 s)",
        ),
        (["arm_reach", "--dt", "0"], 2, "--dt must be positive"),
        (["arm_reach", "--duration", "1", "--tau", "2"], 2, "give --duration or --tau, not both"),
        (["arm_reach", "-o", "x.txt"], 2, "x.txt: output must be .csv, .mcap or .yaml"),
    ],
)
def test_bad_rollout_input(built_library, args, code, message):
    r = run("rollout", "--library", built_library, *args)
    assert r.exit_code == code
    assert r.stderr.startswith("Error: ") and r.stderr.count("\n") == 1
    assert message in r.stderr


def test_missing_output_folder_leaves_nothing(built_library, tmp_path):
    out = tmp_path / "no" / "reach.csv"
    r = run("rollout", "--library", built_library, "arm_reach", "-o", out)
    assert r.exit_code == 1
    assert r.stderr == f"Error: {out}: folder does not exist\n"
    assert not (tmp_path / "no").exists()


def test_rollout_limits_exit_code_and_fit(built_library):
    base = json.loads(run("rollout", "--library", built_library, "arm_reach", "--json").stdout)
    vmax = 0.5 * max(base["peak_vel"].values())
    r = run("rollout", "--library", built_library, "arm_reach", "--json", "--max-vel", vmax)
    assert r.exit_code == 3
    assert json.loads(r.stdout)["within_limits"] is False
    assert "breaks a limit" in r.stderr
    r = run(
        "rollout",
        "--library",
        built_library,
        "arm_reach",
        "--json",
        "--max-vel",
        vmax,
        "--fit-limits",
    )
    assert r.exit_code == 0
    s = json.loads(r.stdout)
    # twice as slow, and FIT_MARGIN (2e-3) more
    assert s["within_limits"] and s["duration"] == pytest.approx(2 * base["duration"], rel=5e-3)


def test_generalize_goal_grid_summary(built_library):
    r = run(
        "generalize",
        "--library",
        built_library,
        "arm_reach",
        "--goal-grid",
        "panda_joint1=-0.5:0.5:11",
        "--goal-grid",
        "panda_joint2=0:0.2:3",
    )
    assert r.exit_code == 0, r.stderr
    header, data = read_csv_text(r.stdout.replace("true", "1").replace("false", "0"))
    assert header[0] == "run" and header[-1] == "within_limits"
    assert data.shape[0] == 33
    g1 = data[:, header.index("goal_panda_joint1")]
    g2 = data[:, header.index("goal_panda_joint2")]
    assert sorted(set(np.round(g1, 9))) == list(np.round(np.linspace(-0.5, 0.5, 11), 9))
    assert sorted(set(np.round(g2, 9))) == [0.0, 0.1, 0.2]
    assert (data[:, header.index("final_error")] < 1e-3).all()


def test_generalize_goals_file_and_long_csv(built_library, tmp_path):
    goals = tmp_path / "goals.csv"
    goals.write_text("x,y\n0.01,0.02\n0.03,-0.01\n")
    out = tmp_path / "runs.csv"
    r = run(
        "generalize",
        "--library",
        built_library,
        "s_1",
        "--goals",
        goals,
        "-o",
        out,
        "--durations",
        "1,2",
        "--summary",
        tmp_path / "summary.csv",
    )
    assert r.exit_code == 0, r.stderr
    header, data = read_csv_text(out.read_text())
    assert header[:2] == ["run", "t"]
    assert sorted(set(data[:, 0])) == [0, 1, 2, 3]
    one = run(
        "rollout", "--library", built_library, "s_1", "--goal", "0.03,-0.01", "--duration", "2"
    )
    _, single = read_csv_text(one.stdout)
    # The batch superposes shared responses; the single rollout is one product.
    np.testing.assert_allclose(data[data[:, 0] == 3][:, 1:], single, rtol=1e-12, atol=1e-12)
    sh, sd = read_csv_text((tmp_path / "summary.csv").read_text().replace("true", "1"))
    assert list(sd[:, sh.index("duration")]) == [1, 1, 2, 2]


def test_generalize_h5_output(built_library, tmp_path):
    import h5py

    out = tmp_path / "runs.h5"
    r = run("generalize", "--library", built_library, "s_1", "--goal-grid", "x=0:0.05:5", "-o", out)
    assert r.exit_code == 0, r.stderr
    with h5py.File(out) as f:
        assert f["x"].shape[0] == 5 and f["x"].shape[2] == 2
        assert f.attrs["primitive"] == "s_1"
        np.testing.assert_allclose(f["x"][:, -1, 0], np.linspace(0, 0.05, 5), atol=1e-4)


def test_generalize_limits(built_library):
    r = run(
        "generalize",
        "--library",
        built_library,
        "arm_reach",
        "--goal-grid",
        "panda_joint1=-1:1:5",
        "--max-vel",
        "0.4",
    )
    assert r.exit_code == 3
    assert "runs break a limit" in r.stderr
    assert "false" in r.stdout
    r = run(
        "generalize",
        "--library",
        built_library,
        "arm_reach",
        "--goal-grid",
        "panda_joint1=-1:1:5",
        "--max-vel",
        "0.4",
        "--fit-limits",
    )
    assert r.exit_code == 0
    assert "false" not in r.stdout


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("x,y\n0.1,0.2\n0.1,abc\n", "line 3: y is not a number: 'abc'"),
        ("x,y\n0.1\n", "line 2: expected 2 values, got 1"),
        ("x,z\n0.1,0.2\n", "unknown dimension 'z' in the header (dimensions: x, y)"),
        ("x,y\n", "header only, no goals"),
    ],
)
def test_bad_goals_file(built_library, tmp_path, content, message):
    goals = tmp_path / "goals.csv"
    goals.write_text(content)
    out = tmp_path / "runs.csv"
    r = run("generalize", "--library", built_library, "s_1", "--goals", goals, "-o", out)
    assert r.exit_code == 1
    assert r.stderr == f"Error: {goals}: {message}\n"
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give --goals FILE or --goal-grid DIM=LO:HI:N"),
        (["--goal-grid", "x=0:1"], "expected dim=lo:hi:n"),
        (["--goal-grid", "q=0:1:3"], "unknown dimension 'q'"),
        (["--goal-grid", "x=0:1:3", "--durations", "0"], "--durations must be positive"),
    ],
)
def test_bad_generalize_usage(built_library, args, message):
    r = run("generalize", "--library", built_library, "s_1", *args)
    assert r.exit_code == 2
    assert message in r.stderr


def test_library_housekeeping_round_trip(library, tmp_path):
    js = tmp_path / "s_1.json"
    assert run("export", "--library", library, "s_1", "-o", js).exit_code == 0
    r = run("import", "--library", library, js, "--name", "s_copy")
    assert r.exit_code == 0, r.stderr
    a = run("rollout", "--library", library, "s_1").stdout
    b = run("rollout", "--library", library, "s_copy").stdout
    assert a == b
    assert run("mv", "--library", library, "s_copy", "s_again").exit_code == 0
    other = tmp_path / "other.h5"
    assert run("cp", "--library", library, "s_again", "--to", other).exit_code == 0
    assert run("rm", "--library", library, "s_again").exit_code == 0
    names = [
        p["name"]
        for p in json.loads(run("inspect", "--library", library, "--json").stdout)["primitives"]
    ]
    assert "s_again" not in names and "s_1" in names
    assert (
        json.loads(run("inspect", "--library", other, "--json").stdout)["primitives"][0]["name"]
        == "s_again"
    )
    r = run("rm", "--library", library, "nope")
    assert r.exit_code == 1 and "no primitive named 'nope'" in r.stderr


def _exported(library, tmp_path, edit) -> Path:
    js = tmp_path / "s_1.json"
    assert run("export", "--library", library, "s_1", "-o", js).exit_code == 0
    doc = json.loads(js.read_text())
    edit(doc)
    js.write_text(json.dumps(doc))
    return js


def test_import_refuses_a_primitive_its_kind_cannot_rebuild(library, tmp_path):
    js = _exported(library, tmp_path, lambda d: d["data"]["gate"].update(value="bogus"))
    before = Path(library).read_bytes()
    r = run("import", "--library", library, js, "--name", "bad")
    assert r.exit_code == 1
    assert r.stderr == f"Error: {js}: bad: unknown gate 'bogus' (known: linear_tail)\n"
    assert Path(library).read_bytes() == before


def test_import_lists_what_the_primitive_holds_not_what_the_document_says(library, tmp_path):
    def lie(doc):
        doc["index"].update(n_dims=3, duration=99.0, n_kernels=1)

    js = _exported(library, tmp_path, lie)
    assert run("import", "--library", library, js, "--name", "s_copy").exit_code == 0
    listed = {
        p["name"]: p
        for p in json.loads(run("inspect", "--library", library, "--json").stdout)["primitives"]
    }
    for key in ("n_dims", "n_kernels", "duration"):
        assert listed["s_copy"][key] == listed["s_1"][key]


def test_installed_command_runs_as_a_subprocess(built_library, tmp_path):
    exe = shutil.which("dmpctl")
    assert exe, "dmpctl is not installed"
    p = subprocess.run(
        [exe, "rollout", "--library", str(built_library), "s_1", "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["final_error"] < 1e-3
    p = subprocess.run(
        [exe, "rollout", "--library", str(built_library), "nope"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert p.returncode == 1 and p.stderr.startswith("Error: ") and "Traceback" not in p.stderr
    assert SAMPLES.exists()


def test_rollout_around_an_obstacle_on_the_path(built_library, tmp_path):
    base = run("rollout", "--library", built_library, "s_1")
    _, path = read_csv_text(base.stdout)
    mid = path[len(path) // 2, [1, 4]].tolist()  # a point the stroke passes through
    spec = f"{mid[0]!r},{mid[1]!r},r=0.002"
    for method in ("park", "steering"):
        r = run(
            "rollout",
            "--library",
            built_library,
            "s_1",
            f"--obstacle={spec}",
            "--avoidance",
            method,
            "--json",
        )
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert s["min_clearance"] > 0, method  # it does not go through the obstacle
        assert s["avoidance"] == method
    csv_file = tmp_path / "obstacles.csv"
    csv_file.write_text(f"x,y,r\n{mid[0]!r},{mid[1]!r},0.002\n")
    r = run(
        "rollout",
        "--library",
        built_library,
        "s_1",
        "--obstacles",
        csv_file,
        "--json",
        "--duration",
        "3",
        "--dt",
        "0.01",
    )
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["min_clearance"] > 0


def test_bad_obstacles(built_library, tmp_path):
    r = run("rollout", "--library", built_library, "s_1", "--obstacle", "1,2,3")
    assert r.exit_code == 1 or r.exit_code == 2
    assert r.stderr.startswith("Error: ") and "obstacle" in r.stderr
    r = run("rollout", "--library", built_library, "wiping", "--obstacle", "0,0")
    assert r.stderr.startswith("Error: ")


def test_generalize_around_obstacles(built_library, tmp_path):
    base = run("rollout", "--library", built_library, "s_1")
    _, path = read_csv_text(base.stdout)
    mid = path[len(path) // 2, [1, 4]].tolist()
    r = run(
        "generalize",
        "--library",
        built_library,
        "s_1",
        "--goal-grid",
        "x=-0.03:-0.02:3",
        f"--obstacle={mid[0]!r},{mid[1]!r},r=0.002",
        "-o",
        tmp_path / "runs.csv",
        "--summary",
        tmp_path / "s.csv",
    )
    assert r.exit_code == 0, r.stderr
    header, data = read_csv_text(
        (tmp_path / "s.csv").read_text().replace("true", "1").replace("false", "0")
    )
    assert header[-2] == "min_clearance"
    assert (data[:, -2] > 0).all()
    # the long CSV holds the same runs the summary describes
    h2, runs = read_csv_text((tmp_path / "runs.csv").read_text())
    end = runs[runs[:, 0] == 2][-1]
    goal = data[2, [header.index("goal_x"), header.index("goal_y")]]
    err = np.abs(end[[h2.index("x"), h2.index("y")]] - goal).max()
    assert err == pytest.approx(data[2, header.index("final_error")], rel=1e-12)
