"""Shared by the benchmarks: timing medians and writing a section of BENCHMARKS.md."""

from __future__ import annotations

import os
import platform
import re
import statistics
import sys
import time
from collections.abc import Callable
from datetime import date
from pathlib import Path

BENCHMARKS_MD = Path(__file__).resolve().parent.parent / "BENCHMARKS.md"


def median_seconds(fn: Callable[[], object], repeats: int = 7) -> float:
    """Median wall time of ``fn()`` over ``repeats`` runs (call it once first to compile)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def record(section: str, lines: list[str]) -> None:
    """Replace (or append) ``## section`` in BENCHMARKS.md with the lines, date and command."""
    command = "python " + " ".join(("/".join(Path(sys.argv[0]).parts[-2:]), *sys.argv[1:]))
    body = "\n".join(
        [f"## {section}", "", f"{date.today().isoformat()} · `{command}` · {machine()}", "", *lines]
    )
    text = BENCHMARKS_MD.read_text() if BENCHMARKS_MD.exists() else "# Benchmarks\n"
    pattern = re.compile(rf"^## {re.escape(section)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(body + "\n\n", text)
    else:
        text = text.rstrip() + "\n\n" + body + "\n"
    BENCHMARKS_MD.write_text(text.rstrip() + "\n")
