"""The README quotes the time of `robust run` from one source, the benchmark table's
`bench_pipeline` rows: the figures in its opening section must be those rows' "new" column."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _table_new(text: str, row_start: str) -> float:
    for line in text.splitlines():
        if line.startswith(row_start):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            return float(cells[2])  # figure | old | new | old/new | target
    raise AssertionError(f"README: no benchmark row starting {row_start!r}")


def test_the_run_time_in_the_opening_is_the_benchmark_tables():
    text = README.read_text()
    wall = _table_new(text, "| `robust run`, every stage, wall s (`bench_pipeline`")
    cpu = _table_new(text, "| the same, CPU s of all processes")
    opening = text.split("### Requirements")[0]
    m = re.search(r"([0-9.]+) s wall and ([0-9.]+) s of CPU", opening)
    assert m, "the README's opening gives no wall and CPU time of robust run"
    assert (float(m.group(1)), float(m.group(2))) == (wall, cpu)
    # no other time of the whole run in the opening that could disagree with them
    assert not re.search(r"\b\d+ minutes?\b", opening), opening
