"""Where a command's results go, checked once for every command.

:func:`guard_outputs` wraps a command so that, before any work, at most one
output goes to stdout (``-``, ``--json``), no output file is (by device and inode,
through symlinks and hard links) the library in effect or a file the command
reads, and every output folder exists. Output files are written into a staging
folder beside each target and moved over the targets only when the command
succeeds: a command that fails, a broken limit (exit 3) included, leaves no output
file behind (``--keep-output`` moves them anyway, for inspection), so ``make``
runs the rule again.
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import click

from dmpctl.errors import DataError, DmpctlError, UsageError

STDOUT = "-"
_STAGED_KEY = "dmpctl.staged"
_DISCARD_TRIES = 20


def check_replaceable_folder(target: str) -> None:
    """Refuse to replace a folder that is not empty and not a dmpctl Parquet folder output."""
    from dmpctl.io.parquet import MANIFEST, is_part_name

    plain = os.path.normpath(target)  # "file/" is not a folder, and lexists says so
    if os.path.lexists(plain) and not os.path.isdir(plain):
        raise UsageError(f"{target}: names a folder output but is a file")
    if not os.path.isdir(plain):
        return
    entries = os.listdir(plain)
    if entries and not all(e == MANIFEST or is_part_name(e) for e in entries):
        raise UsageError(
            f"{target}: folder holds files other than a dmpctl output's parts and manifest; "
            "name a new or empty folder"
        )


def _replace_folder(staged: str, target: str) -> None:
    """Move the folder ``staged`` to ``target``, replacing an old output folder there."""
    from dmpctl.io.atomic import current_umask, fsync_folder

    target = os.path.abspath(target)
    parent, name = os.path.split(target)
    old = None
    # what mkdir leaves (mkdtemp made it 0700), or the old folder's mode
    mode = os.stat(target).st_mode & 0o7777 if os.path.isdir(target) else None
    os.chmod(staged, 0o777 & ~current_umask(parent) if mode is None else mode)
    if os.path.isdir(target):  # checked replaceable before the job
        old = os.path.join(parent, f".{name}.old-{os.getpid()}-{time.time_ns()}")
        os.rename(target, old)
    os.rename(staged, target)
    fsync_folder(parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def output_kind(path: str | None, allowed: tuple[str, ...]) -> str | None:
    """``csv``, ``mcap``, ``h5`` ... from ``path``'s extension (``-``: CSV on stdout)."""
    if path is None:
        return None
    if path == STDOUT:
        return "csv"
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    ext = {"hdf5": "h5", "yml": "yaml"}.get(ext, ext)
    if ext not in allowed:
        exts = ["." + a for a in allowed]
        listed = ", ".join(exts[:-1]) + " or " + exts[-1] if len(exts) > 1 else exts[0]
        raise UsageError(f"{shown(path)}: output must be {listed}")
    return ext


#: Extensions of formats dmpctl writes or reads, never taken as CSV text.
OTHER_FORMATS = frozenset({"h5", "hdf5", "mcap", "rrd", "yaml", "yml", "parquet", "json"})


def runs_output_kind(
    path: str | None, allowed: tuple[str, ...], other: str | None = None
) -> str | None:
    """:func:`output_kind`, or ``parts`` for a folder output (a trailing ``/``, an existing folder).

    ``other``: the kind of any other extension (else refused), but for the extensions of
    dmpctl's other formats (``runs.h5`` is not CSV text).
    """
    if path is None:
        return None
    if is_folder_output(path):
        return "parts"
    if other is not None:
        ext = os.path.splitext(path)[1].lower().lstrip(".")
        if ext in OTHER_FORMATS and ext not in allowed:
            exts = ", ".join(f".{a}" for a in allowed)
            raise UsageError(f"{shown(path)}: output must be .{other}, {exts} or a folder/")
        return ext if path != STDOUT and ext in allowed else other
    return output_kind(path, allowed)


def check_output_folder(*paths: str | None) -> None:
    """Fail before any work when an output's folder does not exist."""
    for p in paths:
        if p and p != STDOUT and not os.path.isdir(os.path.dirname(os.path.abspath(p))):
            raise DataError(f"{p}: folder does not exist")


def check_one_stdout(words: Iterable[str]) -> None:
    """At most one output on stdout; ``words`` name those that asked for it (``-o -``)."""
    words = list(words)
    if len(words) > 1:
        both = "both" if len(words) == 2 else "all"
        raise UsageError(f"{' and '.join(words)} cannot {both} write to stdout")


def same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` are one file (same device and inode, or same real path)."""
    try:
        sa, sb = os.stat(a), os.stat(b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def check_not_inputs(outputs: Mapping[str, str], inputs: Mapping[str, str]) -> None:
    """Refuse an output file that is an input (``inputs``: what it is -> path) or another output.

    ``outputs``: option word -> path (not ``-``).
    """
    for word, out in outputs.items():
        for what, path in inputs.items():
            if path != STDOUT and same_file(out, path):
                raise UsageError(f"{out}: {word} would replace {what} this command reads")
    seen: dict[str, str] = {}
    for word, out in outputs.items():
        for other, path in seen.items():
            if same_file(out, path):
                raise UsageError(f"{other} and {word} name the same file {out}")
        seen[word] = out


def is_folder_output(path: str) -> bool:
    """Whether ``path`` names a folder: a trailing slash, or an existing folder."""
    return path != STDOUT and (path.endswith(("/", os.sep)) or os.path.isdir(path))


def check_not_inside(folders: Mapping[str, str], inputs: Mapping[str, str]) -> None:
    """Refuse a folder output (option word -> path) that holds a file the command reads."""
    for word, folder in folders.items():
        root = os.path.realpath(folder)
        for what, path in inputs.items():
            real = os.path.realpath(path)
            if path != STDOUT and os.path.commonpath([root, real]) == root:
                raise UsageError(f"{folder}: {word} would replace {what} this command reads")


@dataclass(frozen=True)
class Staged:
    """An output file written as ``path`` in a staging folder beside ``target``.

    The staging folder (``.<name>.tmp-XXXXXXXX``) keeps the target's file name, so
    writers see its extension and name. A folder output (``is_folder``: the
    target names a folder) is the staging folder itself (``path`` ends with ``/``),
    moved into place whole.
    """

    target: str
    folder: str
    is_folder: bool = False

    @property
    def path(self) -> str:
        if self.is_folder:
            return os.path.join(self.folder, "")
        return os.path.join(self.folder, os.path.basename(self.target))

    @classmethod
    def beside(cls, target: str, is_folder: bool = False) -> Staged:
        from dmpctl.io.atomic import temp_prefix

        if is_folder:
            check_replaceable_folder(target)
        elif os.path.isdir(target):
            raise DataError(f"{target}: is a folder")
        name = Path(os.path.abspath(target))
        parent = str(name.parent)
        try:
            folder = tempfile.mkdtemp(prefix=temp_prefix(name), dir=parent)
        except OSError as exc:
            raise DataError(f"{target}: cannot write in folder {parent} ({exc.strerror})") from None
        return cls(target, folder, is_folder)

    def commit(self) -> None:
        """Move the written file over the target (with the old target's mode, as ``open``)."""
        from dmpctl.io.atomic import fsync_folder

        if self.is_folder:
            try:
                _replace_folder(self.folder, self.target)
            except OSError as exc:
                self.discard()
                why = exc.strerror or exc
                raise DataError(
                    f"{self.target}: cannot move the output folder in place ({why})"
                ) from None
            return
        if os.path.exists(self.path):
            with contextlib.suppress(OSError):
                os.chmod(self.path, os.stat(self.target).st_mode & 0o7777)
            os.replace(self.path, self.target)
            fsync_folder(os.path.dirname(os.path.abspath(self.target)))
        self.discard()

    def discard(self) -> None:
        # a task still running elsewhere may create a file meanwhile: try again
        for _ in range(_DISCARD_TRIES):
            shutil.rmtree(self.folder, ignore_errors=True)
            if not os.path.lexists(self.folder):
                return
            time.sleep(0.05)

    def shown(self, text: str) -> str:
        """``text`` with the staged names replaced by the target's."""
        return text.replace(self.path, self.target).replace(self.folder, self.target)


@contextlib.contextmanager
def staged_outputs(
    targets: Mapping[str, str], keep: bool, folders: Iterable[str] = ()
) -> Iterator[dict[str, str]]:
    """Param -> staged path for every output file; committed if the block succeeds.

    On an exception the staged files are deleted (``keep``: committed anyway), and a
    dmpctl error's message names the targets, not the staged files. ``folders``: the
    params whose targets are folder outputs.
    """
    staged: dict[str, Staged] = {}
    try:
        for param, target in targets.items():
            staged[param] = Staged.beside(target, param in folders)
        ctx = click.get_current_context(silent=True)
        if ctx is not None:
            ctx.meta[_STAGED_KEY] = list(staged.values())
        yield {param: s.path for param, s in staged.items()}
    except DmpctlError as e:
        e.args = tuple(_shown_in(staged.values(), str(a)) for a in e.args)
        _finish(staged.values(), keep)
        raise
    except BaseException:
        _finish(staged.values(), keep)
        raise
    _finish(staged.values(), True)


def _finish(staged: Iterable[Staged], commit: bool) -> None:
    for s in staged:
        s.commit() if commit else s.discard()


def _shown_in(staged: Iterable[Staged], text: str) -> str:
    for s in staged:
        text = s.shown(text)
    return text


def shown(path: str) -> str:
    """How the command names ``path`` to its user: a staged output as its target."""
    ctx = click.get_current_context(silent=True)
    return _shown_in(() if ctx is None else ctx.meta.get(_STAGED_KEY, ()), str(path))


def library_in_effect(path: str | None) -> str:
    """The library a command reads: ``--library``, else ``$DMPCTL_LIBRARY`` or the default."""
    if path:
        return path
    from dmpctl.storage import default_library_path

    return str(default_library_path())


def _paths(value) -> list[str]:
    if value is None or value is False:
        return []
    return [value] if isinstance(value, str) else [str(v) for v in value]


def guard_outputs(
    files: Mapping[str, str],
    *,
    flags: Mapping[str, str] | None = None,
    inputs: Mapping[str, str] | None = None,
    folders: Iterable[str] = (),
):
    """Decorate a command (innermost, right above ``def``) with the output checks.

    files : param -> option word of an output file (``-``: stdout), e.g. ``{"output": "-o"}``
    flags : param -> option word of a flag that prints on stdout (``{"as_json": "--json"}``)
    inputs : param -> what a file the command reads is (``{"demo_path": "the --demo file"}``;
        ``"obstacle_args.path"`` names an attribute of a grouped parameter); the library in
        effect (param ``library_path``) is always one.
    folders : params of ``files`` that may name a folder output (a trailing ``/``,
        or an existing folder): staged as a folder, moved into place whole; no
        input may lie inside it.

    Adds ``--keep-output``. The command sees staged paths for its output files; it
    names them to the user through :func:`shown`.
    """
    flags = flags or {}
    inputs = inputs or {}

    def decorate(command):
        @functools.wraps(command)
        def wrapper(*args, keep_output: bool = False, **kw):
            to_stdout = [f"{w} -" for p, w in files.items() if kw.get(p) == STDOUT]
            check_one_stdout(to_stdout + [w for p, w in flags.items() if kw.get(p)])
            targets = {p: kw[p] for p in files if kw.get(p) and kw[p] != STDOUT}
            read = {what: path for p, what in inputs.items() for path in _paths(_value(kw, p))}
            if "library_path" in kw:
                read["the library"] = library_in_effect(kw["library_path"])
            check_output_folder(*targets.values())
            check_not_inputs({files[p]: t for p, t in targets.items()}, read)
            as_folders = {p for p in folders if p in targets and is_folder_output(targets[p])}
            check_not_inside({files[p]: targets[p] for p in as_folders}, read)
            with staged_outputs(targets, keep_output, as_folders) as paths:
                return command(*args, **{**kw, **paths})

        if not files:
            return wrapper
        help_ = "Keep the output files even when the command fails (for inspection)."
        return click.option("--keep-output", is_flag=True, help=help_)(wrapper)

    return decorate


def _value(kw: Mapping, param: str):
    """``kw[param]``, or for ``"group.attr"`` the attribute of ``kw["group"]`` (None if absent)."""
    name, _, attr = param.partition(".")
    value = kw.get(name)
    return getattr(value, attr) if attr and value is not None else value


def write_trajectory(kind: str, output: str, rollout, ros=None, origin=(None, None)) -> None:
    """One rollout (:class:`~dmpctl.core.primitive.Rollout`) as CSV, MCAP or a goal YAML.

    MCAP holds PoseStamped for a pose (a rollout with an orientation), else a JointState
    stream or, with ``ros.message == "joint-trajectory"``, one JointTrajectory; ``.yaml``
    is a FollowJointTrajectory goal. ``ros`` (a :class:`~dmpctl.cli.ros_options.RosOutput`)
    sets topic, frame, start and points; ``origin`` is ``(frame_id, start ns)`` of the
    recording, the defaults of the frame and of an MCAP's start.
    """
    traj = rollout.traj
    if kind == "csv":
        from dmpctl.io.trajcsv import write_trajectory_csv
        from dmpctl.io.writers import atomic_output

        with atomic_output(output) as fh:
            write_trajectory_csv(fh, traj)
        return
    from dmpctl.cli.ros_options import RosOutput
    from dmpctl.io import writers

    ros = ros or RosOutput()
    _check_stamp_fits(ros.stamp_ns, float(traj.t[-1]))
    pose = rollout.orientation is not None
    frame = next(f for f in (ros.frame_id, origin[0], "world" if pose else "") if f is not None)
    start = ros.stamp_ns if ros.stamp_ns is not None else (origin[1] if kind == "mcap" else 0)
    start = start or 0
    if pose:
        if kind != "mcap" or ros.message is not None:
            what = "--message" if kind == "mcap" else "a .yaml goal (FollowJointTrajectory)"
            raise UsageError(
                f"{what} is for joint trajectories; a pose goes to .mcap (PoseStamped)"
            )
        topic = _topic(ros, writers.DEFAULT_TOPICS["geometry_msgs/msg/PoseStamped"])
        p = rollout.path
        writers.write_pose_mcap(output, p.t, p.x, rollout.orientation, topic, frame, t0_ns=start)
    elif kind == "mcap" and ros.message != "joint-trajectory":
        topic = _topic(ros, writers.DEFAULT_TOPICS["sensor_msgs/msg/JointState"])
        writers.write_joint_state_mcap(
            output, traj.t, traj.x, traj.v, traj.names, topic, frame_id=frame, t0_ns=start
        )
    else:
        from dmpctl.io.jointtraj import DEFAULT_MAX_POINTS, joint_points, write_goal_yaml

        n = DEFAULT_MAX_POINTS if ros.max_points is None else ros.max_points
        # header stamp 0 ("now") unless --stamp: a recorded start is in the past, and the
        # controller drops a trajectory that ends in the past; the log time keeps it
        points = joint_points(traj, stamp_ns=ros.stamp_ns or 0, max_points=n)
        if kind == "yaml":
            write_goal_yaml(output, points, frame)
        else:
            topic = _topic(ros, writers.DEFAULT_TOPICS["trajectory_msgs/msg/JointTrajectory"])
            writers.write_joint_trajectory_mcap(
                output, points, topic, frame_id=frame, log_time_ns=start
            )


def _topic(ros, default: str) -> str:
    """``--topic`` (checked even when empty), else ``default``."""
    return default if ros.topic is None else ros.topic


def _check_stamp_fits(stamp_ns: int | None, duration: float) -> None:
    """A usage error when ``--stamp`` plus ``duration`` s ends past 2038-01-19T03:14:07Z
    (a ROS 2 stamp's seconds are an int32)."""
    if stamp_ns is None or (stamp_ns + round(duration * 1e9)) // 1_000_000_000 < 2**31:
        return
    from datetime import UTC, datetime

    end = datetime.fromtimestamp(stamp_ns / 1e9 + duration, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    raise UsageError(
        f"--stamp: the trajectory ({duration:g} s) would end at {end}, after "
        "2038-01-19T03:14:07Z, the last second a ROS 2 stamp holds"
    )


def load_demo(path: str):
    """The first demonstration of ``path``, as read for ``--demo``."""
    from dmpctl.learning import LearnOptions, read_file

    return read_file(path, LearnOptions())[0]


def learned_from(path: str, provenance: Mapping | None) -> list:
    """The demonstrations of ``path`` a primitive was learned from (its provenance's sources).

    A demonstration is one of them when its file's sha256 and its place in the file
    (the source after the file name: topic, segment) match a source; when none
    does (another file), every demonstration of ``path``.
    """
    from dmpctl.learning import LearnOptions, read_file

    # a TF frame's pose is read from the file as it was learned, not its joint states
    options = (provenance or {}).get("options", {})
    read = {k: options[k] for k in ("frame", "base") if options.get(k)}
    demos = read_file(path, LearnOptions(read=read))
    sources = (provenance or {}).get("sources", [])
    learned = {(s.get("sha256"), _place(s.get("source"), s.get("path"))) for s in sources}
    used = [d for d in demos if (d.meta.get("sha256"), _place(d.source, path)) in learned]
    return used or demos


def _place(source: str | None, path: str | None) -> str:
    source = source or ""
    return source[len(path) :] if path and source.startswith(path) else source
