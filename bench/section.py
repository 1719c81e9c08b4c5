"""Put standard input into the ``NAME`` section of bench/results.md.

Usage: ``python bench/bench_io.py | python bench/section.py io "Demonstration reading" CMD``
(the section is replaced between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results.md"


def main() -> int:
    name, title, command = sys.argv[1], sys.argv[2], sys.argv[3]
    body = sys.stdin.read().rstrip()
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    section = (
        f"{begin}\n## {title}\n\nProduced by `{command}` on {stamp} (load average "
        f"{os.getloadavg()[0]:.2f}).\n\n```\n{body}\n```\n{end}\n"
    )
    text = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\n"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + section.rstrip("\n") + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    RESULTS.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
