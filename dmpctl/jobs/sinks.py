"""Where a ``generalize`` job's parts go: the files the client writes, in run order.

:class:`Sinks` holds the open outputs of one job (CSV summary and long format,
HDF5 arrays, Parquet files, the manifests of folder outputs, the Rerun
recording) and feeds each part to them as it arrives. Parts that the tasks
wrote themselves (folder outputs) only leave their manifest entries here.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

from dmpctl.core.primitive import Primitive
from dmpctl.errors import DmpctlWarning
from dmpctl.jobs.avoid import Avoidance
from dmpctl.jobs.summary import summary_header

#: ``Outputs.summary`` for standard output.
STDOUT = "-"


@dataclass
class Tally:
    """What a job tells besides its outputs, filled in as the parts arrive.

    first_break : the first broken run's first broken limit, in words (``run 3:
        panda_joint4 upper position limit -0.0698: 0.12``), or None
    maxima : summary column -> (its largest value, the run): the inverse kinematics'
        tracking errors (:data:`dmpctl.robot.ik.IK_COLUMNS`) of a Cartesian primitive's
        runs executed by a robot's joints
    """

    first_break: str | None = None
    maxima: dict[str, tuple[float, int]] = field(default_factory=dict)

    def add(self, part: Any, broken_before: int) -> None:
        """Part ``part`` (a :class:`~dmpctl.jobs.generalize.Part`), after ``broken_before``
        broken runs in the parts before it."""
        if part.first_break is not None and not broken_before:
            self.first_break = part.first_break
        for key, (value, run) in part.maxima.items():
            if key not in self.maxima or value > self.maxima[key][0]:
                self.maxima[key] = (value, run)


@dataclass
class Sinks:
    """The open outputs of a job (None: not written), fed part by part in run order."""

    summary_fh: Any = None
    streaming: bool = False
    csv_fh: Any = None
    h5: Any = None
    summary_pq: Any = None
    runs_pq: Any = None
    paths: list | None = None
    entries: dict[str, list[dict]] = field(default_factory=lambda: {"summary": [], "runs": []})

    @classmethod
    def open(cls, stack, prim: Primitive, name: str, sweep, outputs, plan) -> Sinks:
        """The outputs of ``outputs`` opened on ``stack`` (closed, or discarded, with it).

        sweep, outputs : the job's :class:`~dmpctl.jobs.generalize.Sweep` and ``Outputs``
        plan : the summary's extra columns and the tasks' ``Wanted``
        """
        from dmpctl.io.parquet import open_table
        from dmpctl.io.writers import atomic_output

        columns, wanted = plan
        sinks = cls(paths=[] if outputs.rrd else None)
        if outputs.summary is not None and wanted.summary:
            sinks.summary_fh = stack.enter_context(atomic_output(outputs.summary))
            sinks.summary_fh.write(",".join(summary_header(prim, columns)) + "\n")
            sinks.streaming = outputs.summary == STDOUT
        elif outputs.summary is not None and wanted.summary_dir is None:
            sinks.summary_pq = stack.enter_context(
                open_table(outputs.summary, wanted.summary_table)
            )
        if outputs.format == "csv":
            from dmpctl.io.trajcsv import trajectory_header

            sinks.csv_fh = stack.enter_context(atomic_output(outputs.trajectories))
            header = trajectory_header(sweep.run_names(prim))
            sinks.csv_fh.write(",".join(["run", *header]) + "\n")
        elif outputs.format == "h5":
            from dmpctl.io.batch_h5 import BatchH5Writer

            sinks.h5 = BatchH5Writer(
                outputs.trajectories, sweep.n_runs, sweep.run_names(prim), name, prim.point_names
            )
        elif outputs.format == "parquet":
            sinks.runs_pq = stack.enter_context(open_table(outputs.trajectories, wanted.runs_table))
        return sinks

    def add(self, part) -> None:
        """One :class:`~dmpctl.jobs.generalize.Part`'s rows (parts come in run order)."""
        if self.summary_fh is not None:
            self.summary_fh.write(part.summary)
            if self.streaming:
                self.summary_fh.flush()
        if self.csv_fh is not None:
            self.csv_fh.write(part.csv)
        if self.summary_pq is not None:
            self.summary_pq.write(part.summary_rows)
        if self.runs_pq is not None:
            self.runs_pq.write(part.runs_rows)
        for table, entry in part.files.items():
            self.entries[table].append(entry)
        if part.batches is not None:
            _keep(part, self.h5, self.paths)

    def finish(self, outputs, wanted, sweep) -> None:
        """Close the files, write the folder outputs' manifests (last) and the recording."""
        from dmpctl.io.parquet import write_manifest

        for writer in (self.h5, self.summary_pq, self.runs_pq):
            if writer is not None:
                writer.close()
        if wanted.summary_dir is not None:
            write_manifest(wanted.summary_dir, wanted.summary_table, self.entries["summary"])
        if wanted.runs_dir is not None:
            write_manifest(wanted.runs_dir, wanted.runs_table, self.entries["runs"])
        if outputs.rrd:
            arm, avoid = sweep.arm, sweep.avoid
            if sweep.joints is not None:  # a robot's joints execute the runs
                arm, avoid = sweep.joints.arm, sweep.joints.avoid
            _write_rrd(outputs.rrd, self.paths, avoid, arm)


def _keep(part, h5, paths: list | None) -> None:
    """The batches of ``part`` (first run, rollout, the joints executing it or None)."""
    runs = part.runs
    for run0, b, joints in part.batches:
        tr = b.traj if joints is None else joints
        for k in range(b.n_runs):
            run = run0 + k
            j = run - part.first_run
            if h5 is not None:
                h5.add(
                    run,
                    tr.t,
                    tr.x[k],
                    tr.v[k],
                    tr.a[k],
                    runs.start[j],
                    runs.goal[j],
                    float(runs.duration[j]),
                )
            if paths is not None:
                pose = None if b.orientation is None else (b.path.x[k], b.orientation[k])
                paths.append((b.path.run(k), pose, None if joints is None else joints.run(k)))


def _write_rrd(path: str, paths: list, avoid: Avoidance | None, arm) -> None:
    """Every run's path (and pose); ``arm`` moves along the joints (the runs' own, or
    those executing them)."""
    from dmpctl.viz.rerun_log import write_rrd

    poses = [p for _, p, _ in paths] if paths and paths[0][1] is not None else None
    obstacles = None if avoid is None else avoid.obstacles
    joints = [tr if q is None else q for tr, _, q in paths]
    note = write_rrd(
        path,
        [tr for tr, _, _ in paths],
        poses=poses,
        obstacles=None if obstacles is None else obstacles.centers,
        obstacle_radii=None if obstacles is None else obstacles.radii,
        robot=None if arm is None else (arm, joints),
    )
    if note is not None:
        warnings.warn(f"the recording holds {note}", DmpctlWarning, stacklevel=2)
