#!/usr/bin/env bash
# Every benchmark, one after the other, each writing its section of bench/results.md.
# Run on a quiet machine: bash bench/run_all.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash bench/setup_env.sh
PY=.bench-venv/bin/python
$PY bench/bench_core.py
$PY bench/bench_cli.py
$PY bench/bench_io.py | $PY bench/section.py io "Demonstration reading (issue 3)" "$PY bench/bench_io.py"
$PY bench/bench_library.py | $PY bench/section.py library "Library (issue 4)" "$PY bench/bench_library.py"
$PY bench/bench_csv_exports.py | $PY bench/section.py csv_exports "CSV exports (issue 14)" "$PY bench/bench_csv_exports.py"
$PY bench/bench_kinds.py
$PY bench/bench_obstacles.py
$PY bench/bench_placement.py
$PY bench/bench_fidelity.py | $PY bench/section.py fidelity "Fidelity (issue 17)" "$PY bench/bench_fidelity.py"
$PY bench/bench_parallel.py
$PY bench/bench_parallel.py --parquet
$PY bench/bench_outputs.py | $PY bench/section.py outputs "Run outputs (issue 20)" "$PY bench/bench_outputs.py"
$PY bench/bench_fleet.py | $PY bench/section.py fleet "Fleet-sized library (issue 20)" "$PY bench/bench_fleet.py"
$PY bench/bench_ros_points.py
$PY bench/bench_robot.py | $PY bench/section.py robot "Robot kinematics (issue 15)" "$PY bench/bench_robot.py"
$PY bench/bench_parameterized.py --readme | $PY bench/section.py parameterized "Parameterized primitives: leave-one-out (issue 21)" "$PY bench/bench_parameterized.py --readme"
$PY bench/bench_bags.py | $PY bench/section.py bags "ROS bags (issue 14)" "$PY bench/bench_bags.py"
$PY bench/bench_limits.py | $PY bench/section.py limits "Limits in continuous time (issue 17)" "$PY bench/bench_limits.py"
$PY bench/bench_compose.py | $PY bench/section.py compose "Tasks: hand-overs and blending (issue 17)" "$PY bench/bench_compose.py"
