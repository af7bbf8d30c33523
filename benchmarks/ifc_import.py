"""IFC import time: a generated model of about 1,000 elements, and the three real sample models.

The generated model is the case-study tower built up to storey 31, every module its own element
(31 storeys x 32 modules + the core = 993 elements), written with IfcOpenShell's API. Each model
is imported end to end (``site_from_ifc``: worker process, geometry iterator on every core,
boxes, merging, automatic cranes, validation) several times; the median is reported.

    .venv/bin/python benchmarks/ifc_import.py            # prints, and records in BENCHMARKS.md
    .venv/bin/python benchmarks/ifc_import.py --no-record
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from liftpath.files import atomic_write
from liftpath.site.casestudy import (
    CORE_SLOTS,
    JOINT,
    MODULE_SIZE,
    PITCH,
    ROW_Y,
    SLOTS,
    STOREY_HEIGHT,
    case_study,
    slot_x,
)
from liftpath.site.ifc import site_from_ifc
from liftpath.site.ifc_export import write_site_ifc
from liftpath.site.model import Obstacle, Site

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / ".." / "shared" / "data" / "ifc"
REAL = ("duplex.ifc", "AC20-FZK-Haus.ifc", "IfcOpenHouse_IFC4.ifc")
STOREYS = 31
SECTION = "## IFC import"


def generated_site(storeys: int = STOREYS) -> Site:
    """The case-study tower with every module of storeys 1..``storeys`` standing."""
    length, width, height = MODULE_SIZE
    boxes = [
        Obstacle(
            id=f"M{s:02d}-{row}{slot:02d}",
            kind="module",
            center=(slot_x(slot), y, (s - 1) * STOREY_HEIGHT + height / 2),
            size=(width, length, height),
            storey=s,
        )
        for s in range(1, storeys + 1)
        for row, y in ROW_Y.items()
        for slot in range(SLOTS)
        if slot not in CORE_SLOTS
    ]
    top = (storeys + 1.5) * STOREY_HEIGHT
    core = Obstacle(
        "CORE", "core", (0.0, 0.0, top / 2), (len(CORE_SLOTS) * PITCH - JOINT, 18.0, top)
    )
    return Site(
        name=f"generated tower, {storeys} storeys",
        cranes=case_study().cranes,
        obstacles=(*boxes, core),
    )


def median_import(path: Path, runs: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = site_from_ifc(path)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def record(lines: list[str]) -> None:
    path = ROOT / "BENCHMARKS.md"
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    section = "\n".join([SECTION, "", *lines]) + "\n"
    if SECTION in text:
        head, _, rest = text.partition(SECTION)
        tail = rest[rest.find("\n## ") + 1 :] if "\n## " in rest else ""
        text = head + section + ("\n" + tail if tail else "")
    else:
        text = text.rstrip("\n") + "\n\n" + section
    atomic_write(path, text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        generated = Path(tmp, "tower-31.ifc")
        t0 = time.perf_counter()
        write_site_ifc(generated_site(), generated)
        write_s = time.perf_counter() - t0
        for label, path in [("generated tower (31 storeys)", generated)] + [
            (name, DATA / name) for name in REAL
        ]:
            seconds, result = median_import(path, args.runs)
            rows.append(
                f"| {label} | {result.model.schema} | {len(result.model.elements)} | "
                f"{result.boxes} | {len(result.site.obstacles)} | {seconds:.2f} |"
            )
            print(rows[-1], flush=True)
    cpus = len(os.sched_getaffinity(0))
    load = os.getloadavg()[0]
    lines = [
        f"{datetime.date.today().isoformat()}, `.venv/bin/python benchmarks/ifc_import.py`, "
        f"{platform.processor() or platform.machine()}, {cpus}-core CPU (shared), Python "
        f"{platform.python_version()}, load average {load:.1f} at the end. End-to-end "
        "`site_from_ifc` (worker process, geometry "
        f"iterator on {cpus} threads, boxes, merging within 0.05 m, automatic cranes, "
        f"validation), median of {args.runs} runs. Writing the generated model with "
        f"IfcOpenShell's API took {write_s:.1f} s.",
        "",
        "| model | schema | elements | boxes | obstacles after merging | import s |",
        "|---|---|---|---|---|---|",
        *rows,
    ]
    print("\n".join(lines))
    if not args.no_record:
        record(lines)


if __name__ == "__main__":
    main()
