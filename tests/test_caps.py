"""Resource caps and clean failures (issue 18): small inputs that asked for gigabytes, tracebacks,
NaN written with exit 0, stored values accepted that are not valid. Each ends in one error."""

import re
import shutil

import h5py
import numpy as np
import pytest
from cli_helpers import REPO, SAMPLES, run
from core_demos import smooth_demo

from dmpctl.core import caps
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import learn
from dmpctl.core.discrete.model import DMP
from dmpctl.core.primitive import BatchRequest, RolloutRequest
from dmpctl.core.rhythmic.model import RhythmicDMP
from dmpctl.core.timegrid import check_grid, time_grid
from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos
from dmpctl.learning import LearnOptions, fit, learned
from dmpctl.tasks.model import task_from_record, task_to_record
from dmpctl.tasks.taskfile import parse_task

SHIPPED = REPO / "library" / "primitives.h5"
CAP = re.escape("more than the cap of 1000000 (raise it with DMPCTL_MAX_SAMPLES)")


@pytest.fixture(scope="module")
def dmp():
    return learn([smooth_demo()], 20)


@pytest.fixture
def shipped(tmp_path):
    """A private copy of the shipped library."""
    dst = tmp_path / "lib.h5"
    shutil.copy(SHIPPED, dst)
    return dst


def one_error(r, code):
    """The command failed with ``code`` and one ``Error:`` line, no traceback or warning."""
    assert r.exit_code == code, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), r.stderr
    assert "nan" not in r.stdout.lower() and "inf" not in r.stdout.lower()
    return lines[0]


# -- the caps module ---------------------------------------------------------------------------


def test_every_cap_has_a_default_and_a_unit():
    names = [c.name for c in caps.CAPS]
    assert len(set(names)) == len(names)
    for c in caps.CAPS:
        assert c.default >= 1 and c.unit
        assert c.env is None or c.env.startswith("DMPCTL_MAX_")


def test_the_documented_table_lists_every_cap():
    text = (REPO / "docs" / "limits.md").read_text(encoding="utf-8")
    section = text[text.index("## Resource caps") :]
    rows = [line.split("|")[1:4] for line in section.splitlines() if line.startswith("| ")]
    rows = [tuple(c.strip().strip("`") for c in row) for row in rows[1:]]
    assert rows == [(c.name, str(c.default), c.env or "—") for c in caps.CAPS]


def test_an_environment_variable_raises_a_cap(monkeypatch):
    with pytest.raises(UsageError, match=CAP):
        caps.check_samples(2_000_000, "grid")
    monkeypatch.setenv("DMPCTL_MAX_SAMPLES", "3e6")
    caps.check_samples(2_000_000, "grid")
    monkeypatch.setenv("DMPCTL_MAX_SAMPLES", "lots")
    with pytest.raises(UsageError, match="DMPCTL_MAX_SAMPLES must be a positive integer"):
        caps.check_samples(1, "grid")


def test_job_and_goal_grid_caps_count_without_overflow():
    caps.check_job(1000, 1000, 7)
    with pytest.raises(
        UsageError, match=r"100000 runs x 100000 steps x 7 dimensions: 70000000000 values"
    ):
        caps.check_job(100_000, 100_000, 7)
    caps.check_goal_grid([1000, 1000])
    with pytest.raises(UsageError, match=r"goal grid of 10000 x 10000: 100000000 goals"):
        caps.check_goal_grid([10_000, 10_000])
    with pytest.raises(UsageError, match="DMPCTL_MAX_GOALS"):
        caps.check_goal_grid([100_000_000])


def test_nesting_depth_ignores_strings_and_comments():
    assert caps.nesting_depth('{"a": [[1, "[[[[{{"]]}') == 3
    assert caps.nesting_depth('a = [[1]]  # [[[[\nb = "[[["\n[[step]]\n', toml=True) == 2
    assert caps.nesting_depth("a.b.c = 1.5\n", toml=True) == 2


# -- samples per rollout (item 3) ---------------------------------------------------------------


@pytest.mark.parametrize(
    "args, message",
    [
        ((1.5, 1e-9), "duration 1.5 s at dt 1e-09 s: 1500000001 samples"),
        ((1e9, 0.01), "duration 1e+09 s at dt 0.01 s: 100000000001 samples"),
        ((1e300, 1e-300), "duration 1e+300 s at dt 1e-300 s: inf samples"),
    ],
)
def test_time_grid_refuses_too_many_samples_before_allocating(args, message):
    with pytest.raises(UsageError, match=re.escape(message) + ", " + CAP):
        time_grid(*args)


def test_time_grid_caps_t_end_and_check_grid_too():
    with pytest.raises(UsageError, match="t_end 1e\\+08 s at dt 0.01 s"):
        time_grid(1.0, 0.01, t_end=1e8)
    with pytest.raises(UsageError, match="grid: 1000001 samples"):
        check_grid(np.arange(1_000_001) * 1e-3)
    assert time_grid(1.0, 0.01).shape == (101,)


def test_rollouts_of_every_kind_refuse_the_cap(dmp):
    with pytest.raises(UsageError, match=CAP):
        dmp.rollout(RolloutRequest(dt=1e-9))
    with pytest.raises(UsageError, match=CAP):
        dmp.rollout(RolloutRequest(time_scale=1e9))
    with pytest.raises(UsageError, match=CAP):
        dmp.rollout_batch(BatchRequest(duration=1e9))


@pytest.mark.parametrize(
    "args",
    [
        ("rollout", "s_1", "--dt", "1e-9"),
        ("rollout", "s_1", "--duration", "1e9"),
        ("rollout", "s_1", "--tau", "1e9"),
        ("rollout", "wiping", "--cycles", "1e9"),
        ("rollout", "s_1", "--max-acc", "1e-300", "--fit-limits"),
        ("generalize", "s_1", "--goal-grid", "x=0:1:3", "--durations", "1e9"),
        ("generalize", "s_1", "--goal-grid", "x=0:1:3", "--dt", "1e-9"),
    ],
)
def test_commands_refuse_rollouts_over_the_cap(shipped, tmp_path, args):
    r = run(*args, "--library", shipped, "-o", tmp_path / "out.csv")
    assert re.search(CAP, one_error(r, 2))
    assert not (tmp_path / "out.csv").exists()


# -- kernels per sample count -------------------------------------------------------------------


def test_learn_refuses_kernels_over_the_caps():
    demos = read_demos(SAMPLES / "strokes" / "s_1.csv")
    with pytest.raises(UsageError, match=r"n_kernels: 20000 kernels, more than the cap of 1000 "):
        fit(demos, LearnOptions(n_kernels=20000))
    long = Demo(np.linspace(0, 10, 200_000), np.sin(np.linspace(0, 10, 200_000))[:, None])
    with pytest.raises(UsageError, match=r"1000 kernels x 200000 samples: 200000000 values"):
        fit([long], LearnOptions(n_kernels=1000))


def test_learn_command_refuses_20000_kernels(tmp_path):
    r = run(
        "learn",
        SAMPLES / "strokes" / "s_1.csv",
        "--name",
        "k",
        "--kernels",
        "20000",
        "--library",
        tmp_path / "lib.h5",
    )
    assert "DMPCTL_MAX_KERNELS" in one_error(r, 2)


def test_resampling_cap_names_its_variable(tmp_path):
    demo = smooth_demo()
    from dmpctl.io import prepare

    with pytest.raises(DataError, match="DMPCTL_MAX_DEMO_SAMPLES"):
        prepare(demo, resample=True, dt=1e-8)


# -- task waits, holds and nesting --------------------------------------------------------------


@pytest.mark.parametrize("key", ["wait", "hold", "duration"])
def test_task_file_caps_seconds(key):
    text = f'[[step]]\nprimitive = "s_1"\n{key} = 1e9\n'
    with pytest.raises(DataError, match=f"t.toml: step 1: {key}: 1000000000 s, more than the cap"):
        parse_task(text, "t.toml")


@pytest.mark.parametrize(
    "body",
    [
        "a = " + "[" * 100_000 + "]" * 100_000,
        "a = " + "{b=" * 5000 + "1" + "}" * 5000,
        "a" + ".a" * 100_000 + " = 1",
    ],
    ids=["arrays", "inline-tables", "dotted-keys"],
)
def test_task_file_nested_too_deep_is_refused_before_parsing(body):
    with pytest.raises(DataError, match="t.toml: nested too deep: .* more than the cap of 64"):
        parse_task(body + "\n", "t.toml")


def test_compose_refuses_a_38_byte_task_that_waits_1e7_s(shipped, tmp_path):
    task = tmp_path / "t.toml"
    task.write_text('[[step]]\nprimitive = "s_1"\nwait = 1e7\n')
    r = run("compose", task, "--library", shipped, "-o", tmp_path / "out.csv")
    assert "DMPCTL_MAX_WAIT" in one_error(r, 1)


def test_stored_task_timings_are_checked():
    from dmpctl.storage.record import Record

    record = task_to_record(parse_task('[[step]]\nprimitive = "s_1"\n'), ("x", "y"), meta={})

    def edited(**data):
        return Record(record.kind, {**record.data, **data}, record.meta)

    with pytest.raises(DataError, match="step 1: hold: 1000000000 s, more than the cap"):
        task_from_record(edited(hold=np.array([1e9])), "t")
    with pytest.raises(DataError, match=r"malformed task record \(wait of step 1 is -1.0\)"):
        task_from_record(edited(wait=np.array([-1.0])), "t")
    deep = '{"a": ' + "[" * 100_000 + "]" * 100_000 + "}"
    with pytest.raises(DataError, match="options must be JSON objects"):
        task_from_record(edited(options=(deep,)), "t")


# -- tracebacks (item 5) ------------------------------------------------------------------------


def test_timestamps_1e_300_apart_are_refused(tmp_path):
    t = np.arange(20) * 1e-300
    with pytest.raises(DataError, match=r"timestamps 1e-300 s apart at sample \d+; steps shorter"):
        Demo(t, np.sin(np.arange(20.0))[:, None])
    csv = tmp_path / "tiny.csv"
    csv.write_text("t,x\n" + "".join(f"{a!r},{float(np.sin(a * 1e299))!r}\n" for a in t.tolist()))
    r = run("learn", csv, "--name", "tiny", "--library", tmp_path / "lib.h5")
    assert "steps shorter than 1e-12 s" in one_error(r, 1)


def test_stored_tau_of_two_values_is_refused(dmp):
    m = dmp.to_mapping()
    m["tau"] = np.array([1.5, 1.5])
    with pytest.raises(DataError, match=r"p: tau must be a number, got array\(\[1.5, 1.5\]\)"):
        DMP.from_mapping(m, "p")


# -- NaN and infinity (item 6) ------------------------------------------------------------------


def test_an_overflowing_rollout_is_one_error(dmp):
    with pytest.raises(DataError, match=r"the rollout overflows: its \w+ is not finite"):
        dmp.rollout(RolloutRequest(goal=np.full(dmp.n_dims, 1e308)))
    with pytest.raises(DataError, match=r"run 1, t = "):
        dmp.rollout_batch(BatchRequest(goals=np.array([[0.0] * dmp.n_dims, [1e308] * dmp.n_dims])))


def test_rollout_json_with_goal_1e308_writes_no_nan(shipped, tmp_path):
    r = run("rollout", "s_1", "--goal", "1e308,1e308", "--json", "--library", shipped)
    assert "the rollout overflows" in one_error(r, 1)
    r = run(
        "rollout", "s_1", "--goal", "1e308,1e308", "-o", tmp_path / "o.csv", "--library", shipped
    )
    one_error(r, 1)
    assert not (tmp_path / "o.csv").exists()


def test_generalize_summary_with_goal_1e308_is_one_error(shipped):
    r = run(
        "generalize", "s_1", "--goal-grid", "x=0:1e308:2", "--summary", "-", "--library", shipped
    )
    assert "the rollout overflows" in one_error(r, 1)


def test_library_weights_of_1e308_are_one_error(shipped, tmp_path):
    with h5py.File(shipped, "r+") as f:
        g = f["primitives/s_1"]
        w = np.full(g["weights"].shape, 1e308)
        del g["weights"]
        g["weights"] = w
    r = run("rollout", "s_1", "--json", "--library", shipped)
    assert "the rollout overflows" in one_error(r, 1)


def test_learning_a_1e308_csv_is_one_overflow_error(tmp_path):
    csv = tmp_path / "big.csv"
    t = np.arange(40) * 0.01
    csv.write_text(
        "t,x\n" + "".join(f"{a!r},{float(1e308 * np.sin(5 * a))!r}\n" for a in t.tolist())
    )
    with pytest.raises(DataError, match=r"values too large \(overflow\)"):
        learned("big", read_demos(csv), LearnOptions(n_kernels=20))
    r = run("learn", csv, "--name", "big", "--kernels", "20", "--library", tmp_path / "lib.h5")
    assert "values too large (overflow)" in one_error(r, 1)


# -- stored values (item 7) ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("alpha", 0.0, "alpha must be positive and finite, got 0.0"),
        ("K", -1.0, "K must be positive and finite, got -1.0"),
        ("D", np.inf, "D must be positive and finite, got inf"),
        ("tau", "1.5", "tau must be a number, got '1.5'"),
        ("tau", np.array([1.5]), "tau must be a number"),
        ("dt", 0.0, "dt must be positive and finite, got 0.0"),
        ("version", 99, "unsupported discrete primitive version 99"),
        ("widths", -np.ones(20), "widths must be positive, got -1.0"),
        ("widths", np.zeros(20), "widths must be positive, got 0.0"),
        ("centers", np.ones(3), r"centers must have shape \(20,\), got \(3,\)"),
        ("weights", np.array([["a", "b"]]), "weights must be numbers"),
        ("x0", np.array(["1.5", "2.5"]), "x0 must be numbers"),
        ("goal", np.array([True, False]), "goal must be numbers"),
    ],
)
def test_invalid_stored_values_are_refused(dmp, key, value, message):
    m = dmp.to_mapping()
    m[key] = value
    with pytest.raises(DataError, match="p: " + message):
        DMP.from_mapping(m, "p")


def test_rhythmic_widths_must_be_positive():
    from dmpctl.catalog import primitive_from_record
    from dmpctl.storage import Library

    mapping = primitive_from_record(Library(SHIPPED).get("wiping")).to_mapping()
    mapping["widths"] = np.zeros_like(mapping["widths"])
    with pytest.raises(DataError, match="p: widths must be positive, got 0.0"):
        RhythmicDMP.from_mapping(mapping, "p")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda g: g.attrs.__setitem__("alpha", 0.0), "alpha must be positive"),
        (lambda g: g.attrs.__setitem__("version", 99), "unsupported discrete primitive version"),
        (lambda g: g.attrs.__setitem__("tau", np.bytes_(b"1.5")), "tau must be a number"),
        (lambda g: g.attrs.__setitem__("tau", np.array([1.5, 1.5])), "tau"),
        (lambda g: _replace(g, "widths", -1.0), "widths must be positive"),
    ],
    ids=["alpha0", "version99", "tau-string", "tau-shape2", "negative-widths"],
)
def test_commands_refuse_invalid_stored_values(shipped, tmp_path, edit, message):
    with h5py.File(shipped, "r+") as f:
        edit(f["primitives/s_1"])
    before = shipped.read_bytes()
    for args in (("rollout", "s_1", "-o", tmp_path / "o.csv"), ("inspect", "s_1")):
        r = run(*args, "--library", shipped)
        assert message in one_error(r, 1)
    assert shipped.read_bytes() == before


def _replace(group, key, first):
    data = group[key][()]
    data[0] = first
    del group[key]
    group[key] = data


# -- CSV notations (item 8) ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "cell, decimal",
    [("1_000", "1000.0"), ("0x1p3", "8.0")],
)
def test_csv_numbers_in_other_notations_are_refused(tmp_path, cell, decimal):
    csv = tmp_path / "n.csv"
    rows = "".join(f"{k * 0.1!r},{k},{cell}\n" for k in range(6))
    csv.write_text("t,x,y\n" + rows)
    message = f"n.csv:2: column 'y': not a decimal number: '{cell}' (write it as {decimal})"
    with pytest.raises(DataError, match=re.escape(message)):
        read_demos(csv)


# -- the command line calls the caps before any work ----------------------------------------


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--goal-grid", "panda_joint1=0:1:10000", "--goal-grid", "panda_joint2=0:1:10000"],
            "Error: goal grid of 10000 x 10000: 100000000 goals, more than the cap of 10000000 "
            "(raise it with DMPCTL_MAX_GOALS)\n",
        ),
        (
            ["--goal-grid", "panda_joint1=0:1:100000000"],
            "Error: goal grid of 100000000: 100000000 goals, more than the cap of 10000000 "
            "(raise it with DMPCTL_MAX_GOALS)\n",
        ),
    ],
)
def test_a_huge_goal_grid_is_refused_before_it_is_built(args, message):
    r = run("generalize", "--library", SHIPPED, "arm_reach", *args)
    assert (r.exit_code, r.stderr) == (2, message)


def test_arrays_of_a_huge_job_are_refused_before_any_run(tmp_path):
    out = tmp_path / "runs.h5"
    args = ["--goal-grid", "panda_joint1=0:1:100000", "-o", out]
    r = run("generalize", "--library", SHIPPED, "arm_reach", *args)
    assert r.exit_code == 2 and not out.exists()
    assert r.stderr == (
        "Error: 100000 runs x 401 steps x 7 dimensions: 280700000 values, more than the cap "
        "of 200000000 (raise it with DMPCTL_MAX_JOB_VALUES)\n"
    )


def test_a_task_whose_grid_would_be_huge_is_refused(tmp_path):
    task = tmp_path / "t.toml"
    task.write_text('[task]\ndt = 1e-9\n[[step]]\nprimitive = "s_1"\n')
    r = run("compose", "--library", SHIPPED, task)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {task}: a task of 1.52 s at dt 1e-09 s: 1520000001 samples, more than the "
        "cap of 1000000 (raise it with DMPCTL_MAX_SAMPLES)\n"
    )
