"""The command line's conventions: data on stdout, messages on stderr, one output on
stdout, no output that replaces an input, no output file left by a failed command."""

import json
import os
import subprocess
import sys

import pytest
from cli_helpers import REPO, SAMPLES, run

from dmpctl.viz.rerun_log import read_rrd_summary

SHIPPED = REPO / "library" / "primitives.h5"


def dmpctl(*args, cwd=None):
    """``dmpctl ARGS`` in a subprocess (real pipes): (returncode, stdout bytes, stderr text)."""
    cmd = [sys.executable, "-m", "dmpctl.cli.main", *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, cwd=cwd)
    return r.returncode, r.stdout, r.stderr.decode()


def test_rrd_streams_to_stdout(tmp_path):
    code, out, err = dmpctl("rollout", "--library", SHIPPED, "arm_reach", "--rrd", "-")
    assert code == 0, err
    rrd = tmp_path / "piped.rrd"
    rrd.write_bytes(out)
    summary = read_rrd_summary(rrd)
    assert summary["/rollout/arm_reach/position/panda_joint1"] == 401
    assert not (tmp_path / "-").exists()


@pytest.mark.parametrize(
    "args",
    [
        ("rollout", "s_1", "-o", "-", "--json"),
        ("rollout", "s_1", "--rrd", "-", "--json"),
        ("rollout", "s_1", "--rrd", "-", "-o", "-"),
        ("generalize", "s_1", "--goal-grid", "x=0:1:2", "-o", "-", "--summary", "-"),
        ("generalize", "s_1", "--goal-grid", "x=0:1:2", "--rrd", "-", "--summary", "-"),
        ("inspect", "s_1", "--json", "--plot", "-"),
    ],
)
def test_two_outputs_on_stdout_refused(built_library, args):
    r = run(args[0], "--library", built_library, *args[1:])
    assert r.exit_code == 2
    assert r.stdout == ""
    assert r.stderr.startswith("Error: ") and "cannot both write to stdout" in r.stderr


def test_compose_two_stdouts_refused(built_library):
    task = REPO / "examples" / "pour_new_cup.toml"
    r = run("compose", task, "-o", "-", "--json", "--library", built_library)
    assert r.exit_code == 2 and "cannot both write to stdout" in r.stderr


@pytest.mark.parametrize(
    "args",
    [
        ("export", "s_1", "-o", "{lib}"),
        ("generalize", "s_1", "--goal-grid", "x=0:1:2", "-o", "{lib}"),
        ("generalize", "s_1", "--goal-grid", "x=0:1:2", "--summary", "{lib}"),
        ("rollout", "s_1", "--rrd", "{lib}"),
        ("rollout", "s_1", "-o", "{link}"),
        ("rollout", "s_1", "-o", "{hard}"),
        ("rollout", "s_1", "--rrd", "x.rrd", "--demo", "{demo}", "-o", "{demo}"),
    ],
)
def test_output_never_replaces_an_input(library, tmp_path, args):
    demo = tmp_path / "demo.csv"
    demo.write_bytes((SAMPLES / "strokes" / "s_1.csv").read_bytes())
    (tmp_path / "link.csv").symlink_to(library)
    os.link(library, tmp_path / "hard.csv")
    before = library.read_bytes()
    names = {"lib": library, "link": tmp_path / "link.csv", "hard": tmp_path / "hard.csv"}
    names["demo"] = demo
    filled = [a.format(**names) for a in args]
    os.chdir(tmp_path)
    r = run(filled[0], "--library", library, *filled[1:])
    assert r.exit_code == 2, r.stderr
    assert "would replace" in r.stderr and r.stderr.count("\n") == 1
    assert library.read_bytes() == before
    assert demo.read_bytes() == (SAMPLES / "strokes" / "s_1.csv").read_bytes()


def test_compose_output_is_not_its_task_file(built_library, tmp_path):
    task = tmp_path / "task.toml"
    task.write_bytes((REPO / "examples" / "pour_new_cup.toml").read_bytes())
    r = run("compose", task, "-o", task, "--library", built_library)
    assert r.exit_code == 2 and "would replace the task file" in r.stderr


def test_failed_limit_leaves_no_output(built_library, tmp_path):
    out, rrd = tmp_path / "slow.csv", tmp_path / "slow.rrd"
    r = run("rollout", "--library", built_library, "arm_reach", "--max-vel", "0.1", "-o", out)
    assert r.exit_code == 3
    assert r.stderr.startswith("Error: ") and "breaks a limit" in r.stderr
    assert list(tmp_path.iterdir()) == []
    args = ("rollout", "--library", built_library, "arm_reach", "--max-vel", "0.1")
    r = run(*args, "-o", out, "--rrd", rrd, "--keep-output")
    assert r.exit_code == 3
    assert out.stat().st_size > 0 and rrd.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slow.csv", "slow.rrd"]


def test_failed_generalize_keeps_the_old_output(built_library, tmp_path):
    out = tmp_path / "s.csv"
    out.write_text("old\n")
    grid = ("--goal-grid", "panda_joint1=-1:1:5", "--max-vel", "0.4", "--summary", out)
    r = run("generalize", "--library", built_library, "arm_reach", *grid)
    assert r.exit_code == 3
    assert out.read_text() == "old\n" and list(tmp_path.iterdir()) == [out]


def test_summary_header_at_once_and_closed_pipe_is_quiet():
    cmd = [sys.executable, "-m", "dmpctl.cli.main", "generalize", "--library", str(SHIPPED)]
    cmd += ["arm_reach", "--goal-grid", "panda_joint1=-1:1:100000", "--summary", "-"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    header = p.stdout.readline().decode()
    row = p.stdout.readline().decode()
    p.stdout.close()  # as `| head -2` does
    assert p.wait(timeout=60) == 0
    assert p.stderr.read() == b""
    assert header.startswith("run,start_panda_joint1,")
    assert row.startswith("0,")


def test_generalize_rrd_says_what_it_logs(built_library, tmp_path):
    rrd = tmp_path / "g.rrd"
    grid = ("--goal-grid", "panda_joint1=-1:1:25", "--rrd", rrd, "--summary", tmp_path / "s.csv")
    r = run("generalize", "--library", built_library, "arm_reach", *grid)
    assert r.exit_code == 0, r.stderr
    assert r.stderr == (
        "Warning: the recording holds time series for the first 20 of 25 runs; no paths "
        "(paths are drawn for 2 or 3 dimensions, the runs have 7)\n"
    )
    r = run("generalize", "--library", built_library, "s_1", *grid[2:], "--goal-grid", "x=0:1:21")
    assert "time series for the first 20 of 21 runs; paths for all" in r.stderr


# -- data on stdout, messages on stderr, for every command ---------------------------------


def test_learn_messages_on_stderr(tmp_path):
    lib = tmp_path / "lib.h5"
    r = run("learn", SAMPLES / "strokes" / "s_1.csv", "--name", "a", "--library", lib)
    assert r.exit_code == 0 and r.stdout == "" and r.stderr.startswith("stored a:")
    r = run("learn", SAMPLES / "strokes" / "s_2.csv", "--name", "b", "--library", lib, "--json")
    assert json.loads(r.stdout)["stored"][0]["name"] == "b" and r.stderr == ""


def test_library_commands_messages_on_stderr(library, tmp_path):
    for args, said in [
        (("cp", "s_1", "--to", tmp_path / "other.h5"), "copied s_1"),
        (("mv", "s_2", "s_two"), "renamed s_2 to s_two"),
        (("rm", "s_two"), "removed s_two"),
    ]:
        r = run(*args, "--library", library)
        assert r.exit_code == 0 and r.stdout == "" and r.stderr.startswith(said)
    r = run("export", "s_1", "--library", library)
    assert json.loads(r.stdout) and r.stderr == ""
    r = run("export", "s_1", "-o", tmp_path / "s_1.json", "--library", library)
    assert r.stdout == "" and r.stderr == ""
    r = run("import", tmp_path / "s_1.json", "--name", "s_again", "--library", library)
    assert r.stdout == "" and r.stderr == "imported s_again\n"


def test_data_commands_data_on_stdout(built_library, tmp_path):
    r = run("rollout", "s_1", "--library", built_library)
    assert r.stdout.startswith("t,x,") and r.stderr == ""
    r = run("generalize", "s_1", "--goal-grid", "x=0:1:3", "--library", built_library)
    assert r.stdout.startswith("run,") and r.stderr == ""
    r = run("inspect", "--library", built_library)
    assert "s_1" in r.stdout and r.stderr == ""
    r = run("inspect", "s_1", "--plot", tmp_path / "p.png", "--library", built_library)
    assert r.stdout == "" and r.stderr == f"wrote {tmp_path / 'p.png'}\n"
    task = REPO / "examples" / "pour_new_cup.toml"
    lib = tmp_path / "pour.h5"
    assert (
        run(
            "learn", SAMPLES / "pour.csv", "--segment", "auto", "--name", "pour", "--library", lib
        ).exit_code
        == 0
    )
    r = run("compose", task, "--library", lib)
    if r.exit_code == 0:
        assert r.stdout.startswith("t,") and "composed" not in r.stdout


def test_inspect_plot_draws_every_learned_demo(tmp_path):
    lib = tmp_path / "lib.h5"
    mcap = SAMPLES / "arm_reach_place.mcap"
    assert run("learn", mcap, "--name", "avg", "--library", lib).exit_code == 0
    from dmpctl.cli.outputs import learned_from

    prov = run("inspect", "avg", "--json", "--library", lib)
    demos = learned_from(str(mcap), json.loads(prov.stdout)["provenance"])
    assert len(demos) == 3
    r = run("inspect", "avg", "--plot", tmp_path / "a.png", "--demo", mcap, "--library", lib)
    assert r.exit_code == 0 and (tmp_path / "a.png").stat().st_size > 0


def test_python_api_load_and_roll_out(built_library):
    import dmpctl

    prim = dmpctl.load("s_1", library=built_library)
    r = prim.rollout(dmpctl.RolloutRequest(goal=prim.goal + 0.01))
    assert r.traj.x.shape[1] == prim.n_dims
    assert dmpctl.load("s_1", dmpctl.Library(built_library)).kind == prim.kind


@pytest.mark.parametrize(
    "message",
    [
        "no primitive named 'nope' in joint_topic/start_joints.h5",
        "no primitive named 'start_joints' in lib.h5",
        "data/time_unit.csv: no such file",
        "meta.start_joints: not a mapping",
    ],
)
def test_parameter_words_inside_paths_and_names_are_left_alone(message):
    from dmpctl.cli.main import for_the_command_line

    assert for_the_command_line(message) == message


def test_a_path_named_like_a_parameter_is_shown_as_it_is(built_library, tmp_path):
    lib = tmp_path / "joint_topic" / "start_joints.h5"
    lib.parent.mkdir()
    lib.write_bytes(built_library.read_bytes())
    r = run("rollout", "nope", "--library", lib)
    assert r.exit_code == 1
    assert f"in {lib}" in r.stderr
