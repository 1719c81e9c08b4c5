import json
import re

import numpy as np
import pytest
from cli_helpers import REPO, SAMPLES, run

from dmpctl.cli.main import COMMANDS


def test_every_command_has_help_with_an_example_and_is_in_the_readme():
    readme = (REPO / "README.md").read_text()
    assert COMMANDS
    for name in COMMANDS:
        r = run(name, "--help")
        assert r.exit_code == 0
        assert "Example" in r.stdout, name
        assert f"dmpctl {name}" in readme, f"{name} is not documented in README.md"
    assert run("--help").exit_code == 0


def test_learn_each_and_inspect_list(tmp_path):
    lib = tmp_path / "lib.h5"
    files = sorted((SAMPLES / "strokes").glob("o_*.csv"))
    r = run("learn", "--library", lib, "--each", *files, "--kernels", "30", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert [s["name"] for s in out["stored"]] == ["o_1", "o_2", "o_3"]
    assert all(s["kernels"] == 30 and s["dims"] == ["x", "y"] for s in out["stored"])
    assert all(s["rmse"] < 1e-4 for s in out["stored"])  # strokes are a few cm: < 0.1 mm
    r = run("inspect", "--library", lib)
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert lines[0].split() == [
        "name",
        "kind",
        "dims",
        "kernels",
        "duration",
        "period",
        "rmse",
        "tags",
        "created",
    ]
    assert [ln.split()[0] for ln in lines[1:]] == ["o_1", "o_2", "o_3"]
    r = run("inspect", "--library", lib, "--json")
    assert [p["name"] for p in json.loads(r.stdout)["primitives"]] == ["o_1", "o_2", "o_3"]


def test_learn_output_line(tmp_path):
    r = run("learn", "--library", tmp_path / "l.h5", SAMPLES / "strokes" / "s_1.csv", "--name", "s")
    assert r.exit_code == 0
    # a message, so on stderr; stdout stays empty for data
    assert re.fullmatch(
        r"stored s: discrete, 2 dims, 50 kernels, 1\.520 s, fit RMSE \S+ \(1 demo\)\n", r.stderr
    )
    assert r.stdout == ""


def test_inspect_one_primitive(built_library):
    r = run("inspect", "--library", built_library, "arm_reach", "--json")
    assert r.exit_code == 0
    info = json.loads(r.stdout)
    assert info["kind"] == "discrete" and info["formulation"] == "pastor"
    assert info["names"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert info["weights_shape"] == [50, 7]
    src = info["provenance"]["sources"][0]
    assert src["topic"] == "/joint_states" and len(src["sha256"]) == 64
    assert info["fit"]["rmse"] > 0
    text = run("inspect", "--library", built_library, "arm_reach").stdout
    assert "formulation:    pastor" in text and "source:" in text


def test_inspect_demo_files():
    r = run("inspect", SAMPLES / "arm_reach_place.mcap", "--json")
    assert r.exit_code == 0
    info = json.loads(r.stdout)
    assert "/joint_states" in json.dumps(info)
    r = run("inspect", SAMPLES / "strokes" / "s_1.csv")
    assert r.exit_code == 0 and "153" in r.stdout


def test_relearning_needs_replace_and_leaves_library_unchanged(library):
    before = library.read_bytes()
    r = run("learn", "--library", library, SAMPLES / "strokes" / "s_1.csv", "--name", "s_1")
    assert r.exit_code == 1
    assert r.stderr.startswith("Error: ") and "s_1" in r.stderr and "--replace" in r.stderr
    assert library.read_bytes() == before
    r = run(
        "learn",
        "--library",
        library,
        SAMPLES / "strokes" / "s_1.csv",
        "--name",
        "s_1",
        "--replace",
        "--kernels",
        "20",
    )
    assert r.exit_code == 0
    info = json.loads(run("inspect", "--library", library, "s_1", "--json").stdout)
    assert info["weights_shape"] == [20, 2]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", r"empty"),
        ("t,x\n", r"header only|no data"),
        ("t,x\n0,1\n1,abc\n2,3\n3,4\n4,5\n", r"bad.csv:3: column 'x': not a number: 'abc'"),
        ("t,x\n0,1\n1,2\n", r"2 samples; at least 5"),
    ],
)
def test_bad_demo_is_refused_and_nothing_is_written(library, tmp_path, content, message):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    before = library.read_bytes()
    r = run("learn", "--library", library, bad, "--name", "bad")
    assert r.exit_code == 1
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("Error: ")
    assert "bad.csv" in r.stderr
    assert re.search(message, r.stderr), r.stderr
    assert library.read_bytes() == before


def test_one_bad_file_in_a_batch_writes_nothing(tmp_path):
    lib = tmp_path / "l.h5"
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,1\n")
    r = run("learn", "--library", lib, "--each", SAMPLES / "strokes" / "s_1.csv", bad)
    assert r.exit_code == 1
    assert not lib.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--name", "a", "--each"], "give either --name NAME or --each"),
        ([], "give either --name NAME or --each"),
        (["--name", "../evil"], "invalid name '../evil'"),
        (["--name", "a", "--kernels", "0"], "number of kernels must be at least 1, got 0"),
        (["--name", "a", "--formulation", "x"], "Invalid value for '--formulation'"),
    ],
)
def test_bad_learn_usage(tmp_path, args, message):
    r = run("learn", "--library", tmp_path / "l.h5", SAMPLES / "strokes" / "s_1.csv", *args)
    assert r.exit_code == 2
    assert r.stderr.startswith("Error: ") and message in r.stderr
    assert not (tmp_path / "l.h5").exists()


def test_unknown_primitive_suggests_close_names(built_library):
    r = run("inspect", "--library", built_library, "arm_raech")
    assert r.exit_code == 1
    assert "did you mean 'arm_reach'" in r.stderr


def test_missing_library_is_an_error(tmp_path):
    r = run("inspect", "--library", tmp_path / "none.h5")
    assert r.exit_code == 1
    assert r.stderr == f"Error: {tmp_path / 'none.h5'}: no such library file\n"


def test_library_from_environment(built_library):
    r = run("inspect", "--json", env={"DMPCTL_LIBRARY": str(built_library)})
    assert r.exit_code == 0
    assert "arm_reach" in r.stdout


def test_ijspeert_warning_is_printed(tmp_path):
    demo = tmp_path / "loop.csv"
    t = np.linspace(0, 1, 100)
    rows = "\n".join(
        f"{a!r},{b!r},{c!r}"
        for a, b, c in zip(t.tolist(), t.tolist(), (np.sin(np.pi * t) ** 2).tolist(), strict=True)
    )
    demo.write_text("t,x,y\n" + rows + "\n")
    r = run(
        "learn", "--library", tmp_path / "l.h5", demo, "--name", "loop", "--formulation", "ijspeert"
    )
    assert r.exit_code == 0
    assert "Warning: " in r.stderr and "dimension 'y'" in r.stderr


def test_plot(built_library, tmp_path):
    png = tmp_path / "arm.png"
    r = run(
        "inspect",
        "--library",
        built_library,
        "arm_reach",
        "--plot",
        png,
        "--demo",
        SAMPLES / "arm_reach_place.csv",
    )
    assert r.exit_code == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "path",
    sorted(
        p.relative_to(SAMPLES).as_posix()
        for p in SAMPLES.rglob("*")
        if p.suffix in (".csv", ".mcap")
    ),
)
def test_inspect_works_on_every_sample_file(path):
    r = run("inspect", SAMPLES / path, "--json")
    assert r.exit_code == 0, r.stderr
    info = json.loads(r.stdout)
    assert info
    assert run("inspect", SAMPLES / path).exit_code == 0


def test_take_selects_demonstrations(tmp_path):
    lib = tmp_path / "l.h5"
    src = SAMPLES / "arm_reach_place.csv"
    r = run("learn", "--library", lib, src, "--take", "2", "--name", "second", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["stored"][0]["demos"] == 1
    info = json.loads(run("inspect", "--library", lib, "second", "--json").stdout)
    assert info["provenance"]["sources"][0]["source"].endswith("(demo 2)")
    assert info["provenance"]["options"]["take"] == [2]
    r = run("learn", "--library", lib, src, "--take", "4", "--name", "x")
    assert r.exit_code == 2
    assert r.stderr == f"Error: {src}: --take 4: the file holds 3 demonstrations\n"
    r = run("learn", "--library", lib, src, "--take", "a", "--name", "x")
    assert r.exit_code == 2 and "--take: 'a' is not a demonstration number" in r.stderr


def test_kernels_auto_and_optimized_placement(tmp_path):
    lib = tmp_path / "l.h5"
    src = SAMPLES / "strokes" / "s_1.csv"
    r = run(
        "learn",
        "--library",
        lib,
        src,
        "--name",
        "a",
        "--kernels",
        "auto",
        "--tolerance",
        "1%",
        "--json",
    )
    assert r.exit_code == 0, r.stderr
    auto = json.loads(r.stdout)["stored"][0]
    assert auto["kernels"] < 50
    extent = 0.05  # the stroke is about 5 cm across: 1% is 0.5 mm
    assert auto["rmse"] <= 0.01 * extent * 1.5
    r = run(
        "learn",
        "--library",
        lib,
        src,
        "--name",
        "o",
        "--kernels",
        "20",
        "--placement",
        "optimized",
        "--json",
    )
    assert r.exit_code == 0, r.stderr
    opt = json.loads(r.stdout)["stored"][0]
    r = run("learn", "--library", lib, src, "--name", "t", "--kernels", "20", "--json")
    equal = json.loads(r.stdout)["stored"][0]
    assert opt["rmse"] <= equal["rmse"]
    info = json.loads(run("inspect", "--library", lib, "o", "--json").stdout)
    assert info["placement"] == "optimized"
    for args, message in (
        (["--kernels", "auto"], "--kernels auto needs --tolerance"),
        (["--kernels", "x"], "--kernels: expected a number or auto, got 'x'"),
        (["--tolerance", "1%"], "--tolerance goes with --kernels auto"),
    ):
        r = run("learn", "--library", lib, src, "--name", "b", *args)
        assert r.exit_code == 2 and message in r.stderr


def test_a_name_clash_is_refused_before_any_work(tmp_path, monkeypatch):
    lib = tmp_path / "l.h5"
    demo = SAMPLES / "strokes" / "s_1.csv"
    assert run("learn", "--library", lib, demo, "--name", "s").exit_code == 0
    before = lib.read_bytes()

    def no_reading(*args, **kwargs):
        raise AssertionError("read the demonstrations before refusing the name")

    monkeypatch.setattr("dmpctl.learning.read_files", no_reading)
    r = run("learn", "--library", lib, demo, "--name", "s", "--dt", "1e-5")
    assert r.exit_code == 1
    message = f"Error: primitive 's' already exists in {lib} (use --replace to overwrite it)\n"
    assert r.stderr == message
    assert lib.read_bytes() == before


def test_columns_selecting_nothing_names_the_file_and_the_option(tmp_path):
    demo = tmp_path / "a.csv"
    demo.write_text("t,a\n0,1\n1,2\n2,3\n")
    r = run("learn", demo, "--name", "q", "--columns", ",", "--library", tmp_path / "lib.h5")
    assert (r.exit_code, r.stderr) == (
        2,
        f"Error: {demo}: --columns selects no column (name at least one)\n",
    )
    assert not (tmp_path / "lib.h5").exists()


def test_inspect_reads_a_csv_as_learn_does(tmp_path):
    """``inspect`` takes the CSV layout options: a headerless export is described."""
    t = np.arange(30) * 0.01
    rows = "".join(f"{a:.2f},{np.sin(a):.6f},{np.cos(a):.6f}\n" for a in t)
    path = tmp_path / "echo.csv"
    path.write_text(rows)
    r = run("inspect", path)
    assert r.exit_code == 1
    assert "no header row" in r.stderr and "--columns" in r.stderr
    r = run("inspect", path, "--columns", "t,x,y", "--json")
    assert r.exit_code == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["dimensions"] == ["x", "y"] and info["samples"] == 30
    assert info["duration_s"] == pytest.approx(0.29)
    # a time column in ms, read as ms: the duration in seconds
    ms = tmp_path / "ms.csv"
    ms.write_text("stamp,x\n" + "".join(f"{10 * i},{i * i}\n" for i in range(30)))
    r = run("inspect", ms, "--time-column", "stamp", "--time-unit", "ms", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["duration_s"] == pytest.approx(0.29)


def test_csv_layout_options_are_refused_elsewhere(built_library):
    mcap = SAMPLES / "arm_reach_place.mcap"
    r = run("inspect", mcap, "--columns", "a", "--time-unit", "ms")
    assert r.exit_code == 2
    assert r.stderr == f"Error: {mcap}: --columns and --time-unit describe a CSV file, not mcap\n"
    r = run("inspect", "arm_reach", "--time-unit", "ms", "--library", built_library)
    assert r.exit_code == 2
    assert r.stderr == "Error: --columns, --time-column and --time-unit describe a CSV file\n"


def test_learn_each_takes_the_files_from_a_list(tmp_path):
    files = sorted((SAMPLES / "strokes").glob("s_*.csv"))
    listing = tmp_path / "files.txt"
    listing.write_text("\n".join(str(f) for f in files[1:]) + "\n  \n\n")
    libs = {k: tmp_path / f"{k}.h5" for k in ("args", "file", "stdin")}
    r = run("learn", "--each", *files, "--library", libs["args"])
    assert r.exit_code == 0, r.stderr
    r = run("learn", "--each", files[0], "--files-from", listing, "--library", libs["file"])
    assert r.exit_code == 0, r.stderr
    r = run("learn", "--each", "--files-from", "-", "--library", libs["stdin"],
            input="\n".join(str(f) for f in files))  # fmt: skip
    assert r.exit_code == 0, r.stderr
    rolled = {
        k: [run("rollout", f.stem, "--library", lib).stdout for f in files]
        for k, lib in libs.items()
    }
    assert rolled["args"] == rolled["file"] == rolled["stdin"]


@pytest.mark.parametrize(
    ("args", "stdin", "message"),
    [
        ([], None, "give the demonstrations: DEMOS... or --files-from FILE"),
        (["--files-from", "-"], "\n\n", "give the demonstrations: DEMOS... or --files-from FILE"),
        (
            ["-", "--files-from", "-"],
            "",
            "standard input cannot be both a demonstration and --files-from",
        ),
    ],
)
def test_learn_without_demonstrations_is_a_usage_error(tmp_path, args, stdin, message):
    lib = tmp_path / "l.h5"
    r = run("learn", "--each", *args, "--library", lib, input=stdin)
    assert r.exit_code == 2
    assert r.stderr == f"Error: {message}\n"
    assert not lib.exists()


def test_inspect_of_a_folder_librarys_path_lists_it(tmp_path):
    lib = tmp_path / "fleet"
    strokes = sorted((SAMPLES / "strokes").glob("s_*.csv"))
    assert run("learn", "--each", *strokes, "--library", f"{lib}/").exit_code == 0
    listed = run("inspect", "--library", f"{lib}/").stdout
    assert "s_2" in listed
    assert run("inspect", lib).stdout == run("inspect", f"{lib}/").stdout == listed
