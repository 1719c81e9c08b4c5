"""Rerun recordings and plots: entity layout, row counts, content, atomic writes, errors."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from dmpctl.core.demo import Demo
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.errors import DataError, UsageError
from dmpctl.viz import plot_rollout, read_rrd_summary, write_rrd

Q = ("position", "velocity", "acceleration")


def traj(n_steps: int = 50, n_dims: int = 2, names: tuple[str, ...] = (), seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_steps)
    x = np.cumsum(rng.normal(size=(n_steps, n_dims)), axis=0) * 0.01
    return Trajectory(t, x, np.gradient(x, t, axis=0), np.zeros_like(x), names)


def series(run: str, names, n: int) -> dict[str, int]:
    return {f"/rollout/{run}/{q}/{d}": n for q in Q for d in names}


def chunks(path, entity: str):
    from rerun.chunk import RrdReader

    return [c for c in RrdReader(path).store().stream() if c.entity_path == entity]


def temporal_column(path, entity: str, column: str) -> np.ndarray:
    import pyarrow as pa

    (chunk,) = [c for c in chunks(path, entity) if not c.is_static]
    values = chunk.to_record_batch().column(column)
    if pa.types.is_duration(values.type):
        values = values.cast("int64")  # nanoseconds
    return np.array(values.to_pylist(), dtype=np.float64)


def no_temp_files(folder) -> bool:
    return not [p for p in os.listdir(folder) if ".tmp-" in p]


# ---------------------------------------------------------------- write_rrd layout


def test_one_2d_run_with_demo(tmp_path):
    run = traj(60, 2, ("x", "y"))
    demo = Demo(np.linspace(3.0, 4.2, 40), np.ones((40, 2)), names=("x", "y"))
    out = tmp_path / "one.rrd"
    write_rrd(out, [run], demo=demo)
    expected = series("0", ("x", "y"), 60) | {
        "/demo/x": 40,
        "/demo/y": 40,
        "/paths/rollouts": 1,
        "/paths/starts": 1,
        "/paths/goals": 1,
        "/paths/demo": 1,
    }
    assert read_rrd_summary(out) == dict(sorted(expected.items()))
    # content, not only counts: values and times (seconds, demo shifted to 0)
    np.testing.assert_allclose(
        temporal_column(out, "/rollout/0/velocity/y", "Scalars:scalars")[:, 0], run.v[:, 1]
    )
    times = temporal_column(out, "/demo/x", "time") / 1e9
    np.testing.assert_allclose(times, demo.t - 3.0, atol=1e-9)
    (strip,) = chunks(out, "/paths/rollouts")
    pts = np.array(strip.to_record_batch().column("LineStrips3D:strips").to_pylist()[0][0])
    assert pts.shape == (60, 3)
    np.testing.assert_allclose(pts[:, :2], run.x, atol=1e-6)  # float32
    assert np.all(pts[:, 2] == 0.0)  # 2-D drawn at z = 0
    assert no_temp_files(tmp_path)


def test_3_run_3d_batch_with_obstacles(tmp_path):
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 2.0, 80)
    x = rng.normal(size=(3, 80, 3))
    batch = BatchTrajectory(t, x, x, x, ("a", "b", "c"))
    out = tmp_path / "batch.rrd"
    write_rrd(
        out,
        batch,
        obstacles=np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]]),
        obstacle_radii=np.array([0.2, 0.3]),
        labels=["left", "mid", "right"],
    )
    expected = {}
    for label in ("left", "mid", "right"):
        expected |= series(label, ("a", "b", "c"), 80)
    expected |= {"/paths/rollouts": 1, "/paths/starts": 1, "/paths/goals": 1, "/obstacles": 1}
    assert read_rrd_summary(out) == dict(sorted(expected.items()))
    (obst,) = chunks(out, "/obstacles")
    rb = obst.to_record_batch()
    assert rb.column("Points3D:radii").to_pylist() == [pytest.approx([0.2, 0.3])]
    (goals,) = chunks(out, "/paths/goals")
    got = np.array(goals.to_record_batch().column("Points3D:positions").to_pylist()[0])
    np.testing.assert_allclose(got, x[:, -1], atol=1e-6)
    # the same batch as a list of Trajectory gives the same layout
    out2 = tmp_path / "list.rrd"
    write_rrd(out2, [batch.run(i) for i in range(3)], labels=["left", "mid", "right"])
    assert set(read_rrd_summary(out2)) == set(expected) - {"/obstacles"}


def test_7d_run_has_no_path(tmp_path):
    out = tmp_path / "arm.rrd"
    names = tuple(f"joint{i}" for i in range(7))
    write_rrd(out, [traj(100, 7, names)])
    assert read_rrd_summary(out) == dict(sorted(series("0", names, 100).items()))


def test_poses(tmp_path):
    n = 30
    run = traj(n, 3)
    angle = np.linspace(0.0, np.pi / 2, n)
    wxyz = np.c_[np.cos(angle / 2), np.zeros(n), np.zeros(n), np.sin(angle / 2)]  # about z
    out = tmp_path / "pose.rrd"
    write_rrd(out, [run], poses=[(run.x, 2.0 * wxyz)])  # unnormalized on purpose
    summary = read_rrd_summary(out)
    assert summary == dict(
        sorted(
            (
                series("0", ("y0", "y1", "y2"), n)
                | {
                    "/paths/rollouts": 1,
                    "/paths/starts": 1,
                    "/paths/goals": 1,
                    "/poses/0": 1,
                    "/poses/0/frame": n,
                }
            ).items()
        )
    )
    quat = temporal_column(out, "/poses/0/frame", "Transform3D:quaternion")
    np.testing.assert_allclose(quat.reshape(n, 4), wxyz[:, [1, 2, 3, 0]], atol=1e-6)  # x,y,z,w
    trans = temporal_column(out, "/poses/0/frame", "Transform3D:translation")
    np.testing.assert_allclose(trans.reshape(n, 3), run.x, atol=1e-6)
    # the last axis arrows: x axis rotated by 90 degrees about z points along +y
    (arrows,) = chunks(out, "/poses/0")
    vec = np.array(arrows.to_record_batch().column("Arrows3D:vectors").to_pylist()[0])
    last_x = vec[-3] / np.linalg.norm(vec[-3])
    np.testing.assert_allclose(last_x, [0.0, 1.0, 0.0], atol=1e-6)


def test_many_runs_series_capped_paths_for_all(tmp_path):
    t = np.linspace(0.0, 1.0, 20)
    x = np.random.default_rng(2).normal(size=(25, 20, 2))
    out = tmp_path / "many.rrd"
    write_rrd(out, BatchTrajectory(t, x, x, x), max_series_runs=2)
    summary = read_rrd_summary(out)
    expected = series("0", ("y0", "y1"), 20) | series("1", ("y0", "y1"), 20)
    expected |= {"/paths/rollouts": 1, "/paths/starts": 1, "/paths/goals": 1, "/log": 1}
    assert summary == dict(sorted(expected.items()))
    (strips,) = chunks(out, "/paths/rollouts")
    assert len(strips.to_record_batch().column("LineStrips3D:strips").to_pylist()[0]) == 25


def test_escaped_names_and_demo_only(tmp_path):
    demo = Demo(np.linspace(0, 1, 10), np.zeros((10, 1)), names=("joint 1",))
    out = tmp_path / "demo.rrd"
    write_rrd(out, [], demo=demo)
    assert read_rrd_summary(out) == {"/demo/joint\\ 1": 10}


def test_rerun_off_still_writes(tmp_path, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    out = tmp_path / "off.rrd"
    write_rrd(out, [traj(10, 1)])
    assert read_rrd_summary(out) == series("0", ("y0",), 10)
    assert os.environ["RERUN"] == "off"
    from rerun.chunk import RrdReader

    assert len(RrdReader(out).blueprints()) == 1


def test_replaces_atomically_and_keeps_old_file_on_error(tmp_path):
    out = tmp_path / "r.rrd"
    write_rrd(out, [traj(10, 2)])
    write_rrd(out, [traj(12, 2)])
    assert read_rrd_summary(out)["/rollout/0/position/y0"] == 12
    assert oct(out.stat().st_mode & 0o777) != oct(0o600)  # not mkstemp's mode
    before = out.read_bytes()
    with pytest.raises(DataError, match="pose 0: xyz has shape"):
        write_rrd(out, [traj(10, 3)], poses=[(np.zeros((9, 3)), np.ones((9, 4)))])
    assert out.read_bytes() == before
    assert no_temp_files(tmp_path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"labels": ["a"]}, "1 labels for 2 runs"),
        ({"labels": ["a", "a"]}, "duplicate run label 'a'"),
        ({"obstacles": np.zeros((2, 4))}, "obstacles: shape (2, 4)"),
        ({"obstacles": np.zeros((2, 2)), "obstacle_radii": [1.0, -1.0]}, "positive"),
    ],
)
def test_bad_input(tmp_path, kwargs, message):
    with pytest.raises(DataError) as err:
        write_rrd(tmp_path / "x.rrd", [traj(), traj()], **kwargs)
    assert message in str(err.value)
    assert os.listdir(tmp_path) == []


def test_missing_folder(tmp_path):
    out = tmp_path / "nope" / "x.rrd"
    with pytest.raises(DataError) as err:
        write_rrd(out, [traj()])
    assert str(err.value) == f"{out}: folder does not exist"
    png = tmp_path / "nope" / "x.png"
    with pytest.raises(DataError) as err:
        plot_rollout(png, traj())
    assert str(err.value) == f"{png}: folder does not exist"


# ---------------------------------------------------------------- read_rrd_summary


def test_reader_rejects_empty_and_broken_files(tmp_path):
    good = tmp_path / "good.rrd"
    write_rrd(good, [traj(200, 3)])
    data = good.read_bytes()
    cases = {
        "zero.rrd": b"",
        "garbage.rrd": b"not an rrd file at all\n" * 10,
        "truncated.rrd": data[: len(data) // 2],
        "no_footer.rrd": data[:-16],
    }
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(DataError, match=f"{name}: not a complete Rerun recording"):
            read_rrd_summary(tmp_path / name)
    with pytest.raises(DataError, match="missing.rrd: file does not exist"):
        read_rrd_summary(tmp_path / "missing.rrd")


def test_reader_rejects_recording_without_data(tmp_path):
    import uuid

    import rerun as rr

    path = tmp_path / "empty_recording.rrd"
    rec = rr.RecordingStream("dmpctl", recording_id=uuid.uuid4())
    rec.save(path)
    rec.flush()
    rec.disconnect()
    assert path.stat().st_size > 0
    with pytest.raises(DataError, match="the recording holds no data"):
        read_rrd_summary(path)


# ---------------------------------------------------------------- plots


def test_plot_png_with_demo(tmp_path):
    import matplotlib.image as mpimg

    run = traj(100, 2, ("x", "y"))
    demo = Demo(np.linspace(1.0, 2.0, 70), np.ones((70, 2)), names=("y", "x"), units=("m", "m"))
    out = tmp_path / "r.png"
    plot_rollout(out, run, demo, title="reach")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert mpimg.imread(out).shape[:2] == (460, 640)  # 6.4 x (2 x 2.0 + 0.6) in at 100 dpi
    assert no_temp_files(tmp_path)


def test_plot_grid_sizes_and_formats(tmp_path):
    import matplotlib.image as mpimg

    out = tmp_path / "arm.png"
    plot_rollout(out, traj(50, 7))
    assert mpimg.imread(out).shape[:2] == (860, 1280)  # 4 rows x 2 columns
    out = tmp_path / "wide.png"
    plot_rollout(out, traj(50, 20))
    assert mpimg.imread(out).shape[:2] == (860, 2560)  # 4 rows x 5 columns, width capped at 25.6 in
    plot_rollout(tmp_path / "r.svg", traj())
    assert b"<svg" in (tmp_path / "r.svg").read_bytes()[:1000]
    plot_rollout(tmp_path / "r.pdf", traj())
    assert (tmp_path / "r.pdf").read_bytes()[:5] == b"%PDF-"
    plot_rollout(tmp_path / "noext", traj())
    assert (tmp_path / "noext").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(UsageError, match=r"cannot plot to '\.jpg' files"):
        plot_rollout(tmp_path / "r.jpg", traj())
    with pytest.raises(DataError, match="demo has 3 dimensions, the rollout 2"):
        plot_rollout(tmp_path / "bad.png", traj(), Demo(np.arange(5.0), np.zeros((5, 3))))
    assert no_temp_files(tmp_path)


# ---------------------------------------------------------------- import cost


def test_importing_viz_loads_neither_rerun_nor_matplotlib():
    code = (
        "import sys, dmpctl.viz, dmpctl.viz.rerun_log, dmpctl.viz.plot\n"
        "bad = [m for m in ('rerun', 'matplotlib') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
