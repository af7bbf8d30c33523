"""The embedded case study: a 42-storey concrete modular residential tower and two tower cranes.

Modelled on the project in the seed paper. A typical floor holds 19 flats in 32 volumetric
modules (8.0 m x 3.6 m x 3.0 m, 20-25 t) in a north and a south row, split by an in-situ concrete
core that stands 1.5 storeys above the module work front. Two flat-top tower cranes stand off
opposite corners with overlapping workspaces; each picks modules from its own truck bay on the far
side of the building, so their lifts cross over the core. TC2's lowest slewing part is 3 m above
TC1's top (the code asks for 2 m) and TC1's jib passes clear of TC2's mast.

The building state is a parameter: ``case_study(storey=7)`` (the default, the paper's case) has
storeys 1-6 installed and storey 7 in progress, with module 9578 lifted by TC1 and module 30330 by
TC2. Storeys below the top finished one are one box per wing and row (their 5 cm joints filled);
the top finished storey and the work front are one box per module.
"""

from __future__ import annotations

import math

from liftpath.site.model import Crane, Module, Obstacle, Pose, Rules, Site

STOREYS = 42
FLATS_PER_FLOOR = 19
STOREY_HEIGHT = 3.1  # module 3.0 m plus bearing pads
MODULE_SIZE = (8.0, 3.6, 3.0)
JOINT = 0.05
PITCH = MODULE_SIZE[1] + JOINT
SLOTS = 19  # per row; slots 8-10 are the core
CORE_SLOTS = (8, 9, 10)
ROW_Y = {"S": -5.0, "N": 5.0}  # row centres: 8 m deep rows either side of a 2 m corridor
CORE_RISE = 1.5  # storeys the core stands above the work front
INSTALLED_FIRST = (5, 6, 7, 11, 12, 13)
"""slots of the work-front storey already set, next to the core, in both rows"""
PAPER_MODULES = {("N", 4): "9578", ("S", 14): "30330"}
"""the paper's two storey-7 modules: TC1 sets 9578 in the west wing, TC2 sets 30330 in the east"""
TRUCK_DECK = 1.5


def slot_x(slot: int) -> float:
    return (slot - 9) * PITCH


def _wing(slot: int) -> str:
    return "W" if slot < CORE_SLOTS[0] else "E"


def _module_slots() -> list[tuple[str, int]]:
    return [(row, s) for row in ("S", "N") for s in range(SLOTS) if s not in CORE_SLOTS]


def _module_id(storey: int, row: str, slot: int) -> str:
    if storey == 7 and (row, slot) in PAPER_MODULES:
        return PAPER_MODULES[(row, slot)]
    return f"M{storey:02d}-{row}{slot:02d}"


def _mass_t(row: str, slot: int) -> float:
    return 20.0 + ((slot * 7 + (row == "N") * 3) % 11) / 2  # 20-25 t, fixed per slot


def _crane(
    cid: str,
    base: tuple[float, float],
    jib_height: float,
    jib_length: float,
    counter_jib: float,
    chart: list[tuple[float, float]],
    slew_deg: float,
) -> Crane:
    """A crane with the default drives (0.8 rpm, 60 m/min, 60 m/min) and a load chart in t."""
    return Crane(
        id=cid,
        base=base,
        jib_height=jib_height,
        jib_length=jib_length,
        counter_jib_length=counter_jib,
        trolley_range=(2.5, jib_length - 1.0),
        hook_range=(3.0, jib_height - 1.0),
        max_speed=(0.8 * 2 * math.pi / 60, 1.0, 1.0),  # 0.8 rpm, 60 m/min, 60 m/min
        max_accel=(0.02, 0.3, 0.3),
        load_chart=tuple((r, t * 1000.0) for r, t in chart),
        start=(math.radians(slew_deg), 10.0, 5.0),
    )


TC1_ABOVE_CORE = 9.65
"""TC1's jib chord above the core top; the cranes climb with the building"""
TC2_ABOVE_TC1 = 8.0
"""TC2 over TC1: TC2's lowest slewing part (the raised hook, 3 m down) clears TC1's top by 3 m"""


def cranes(storey: int) -> tuple[Crane, Crane]:
    """The two cranes, climbed to suit the work front at ``storey``."""
    z1 = (storey + CORE_RISE) * STOREY_HEIGHT + TC1_ABOVE_CORE
    chart1 = [(18, 40), (22, 32.7), (26, 27.7), (30, 24), (34, 21.2), (38, 18.9), (42, 17.1)]
    chart2 = [(20, 40), (25, 36), (30, 30), (35, 25.7), (40, 22.5), (45, 20), (50, 18)]
    return (
        _crane("TC1", (-18.0, -16.0), z1, 42.0, 12.0, chart1, -135.0),
        _crane("TC2", (18.0, 16.0), z1 + TC2_ABOVE_TC1, 50.0, 14.0, chart2, 45.0),
    )


TRUCK_BAYS = {"TC1": (8.0, -22.0), "TC2": (-8.0, 22.0)}


def _building(storey: int, installed_now: set[tuple[str, int]]) -> list[Obstacle]:
    out: list[Obstacle] = []
    length, width, height = MODULE_SIZE
    below = storey - 2  # storeys merged into blocks
    if below >= 1:
        for row, y in ROW_Y.items():
            for wing, slots in (("W", range(0, 8)), ("E", range(11, SLOTS))):
                x0, x1 = slot_x(slots[0]) - width / 2, slot_x(slots[-1]) + width / 2
                top = (below - 1) * STOREY_HEIGHT + height
                out.append(
                    Obstacle(
                        id=f"B01-{below:02d}-{row}{wing}",
                        kind="building",
                        center=((x0 + x1) / 2, y, top / 2),
                        size=(x1 - x0, length, top),
                        name=f"storeys 1-{below}, {'north' if row == 'N' else 'south'} row, "
                        f"{'west' if wing == 'W' else 'east'} wing",
                    )
                )
    for s in (storey - 1, storey):
        if s < 1:
            continue
        for row, slot in _module_slots():
            if s == storey and (row, slot) not in installed_now:
                continue
            out.append(
                Obstacle(
                    id=f"M{s:02d}-{row}{slot:02d}",
                    kind="module",
                    center=(slot_x(slot), ROW_Y[row], (s - 1) * STOREY_HEIGHT + height / 2),
                    size=(width, length, height),
                    storey=s,
                    name=f"module {row}{slot:02d}, storey {s}",
                )
            )
    core_top = (storey + CORE_RISE) * STOREY_HEIGHT
    core_w = len(CORE_SLOTS) * PITCH - JOINT
    out.append(
        Obstacle(
            id="CORE",
            kind="core",
            center=(0.0, 0.0, core_top / 2),
            size=(core_w, 18.0, core_top),
            name="in-situ concrete core",
        )
    )
    return out


def _site_objects() -> list[Obstacle]:
    out = []
    for cid, (x, y) in TRUCK_BAYS.items():
        cab_x = x + 8.3 if x > 0 else x - 8.3
        out += [
            Obstacle(
                id=f"TRUCK-{cid}",
                kind="truck",
                center=(x, y, TRUCK_DECK / 2),
                size=(13.6, 2.5, TRUCK_DECK),
                name=f"module trailer, {cid} truck bay",
            ),
            Obstacle(
                id=f"CAB-{cid}",
                kind="truck",
                center=(cab_x, y, 1.75),
                size=(2.5, 2.5, 3.5),
                name=f"tractor unit, {cid} truck bay",
            ),
        ]
    out += [
        Obstacle(
            id="OFFICE",
            kind="site_object",
            center=(-32.0, -24.0, 2.6),
            size=(12.0, 2.5, 5.2),
            name="site office, two stacked containers",
        ),
        Obstacle(
            id="LAYDOWN",
            kind="site_object",
            center=(30.0, -20.0, 0.75),
            size=(6.0, 3.0, 1.5),
            name="rebar laydown",
        ),
        Obstacle(
            id="FENCE-S",
            kind="site_object",
            center=(0.0, -32.0, 1.2),
            size=(100.0, 0.2, 2.4),
            name="hoarding, south boundary",
        ),
        Obstacle(
            id="FENCE-N",
            kind="site_object",
            center=(0.0, 32.0, 1.2),
            size=(100.0, 0.2, 2.4),
            name="hoarding, north boundary",
        ),
        Obstacle(
            id="NEIGHBOUR",
            kind="building",
            center=(55.0, 20.0, 15.0),
            size=(20.0, 20.0, 30.0),
            name="neighbouring building",
        ),
    ]
    return out


def _lifts(storey: int, installed_now: set[tuple[str, int]]) -> list[Module]:
    modules = []
    for row, slot in _module_slots():
        if (row, slot) in installed_now:
            continue
        crane = "TC1" if _wing(slot) == "W" else "TC2"
        bx, by = TRUCK_BAYS[crane]
        modules.append(
            Module(
                id=_module_id(storey, row, slot),
                size=MODULE_SIZE,
                mass=_mass_t(row, slot) * 1000.0,
                pick=Pose(position=(bx, by, TRUCK_DECK), yaw=0.0),
                place=Pose(
                    position=(slot_x(slot), ROW_Y[row], (storey - 1) * STOREY_HEIGHT),
                    yaw=math.pi / 2,
                ),
                crane=crane,
                storey=storey,
            )
        )
    return modules


def case_study(storey: int = 7, installed_slots: tuple[int, ...] = INSTALLED_FIRST) -> Site:
    """The case-study site with storeys below ``storey`` installed and ``storey`` in progress.

    ``installed_slots`` are the slots (0-18, both rows) of the work-front storey already set. The
    current lifts are the paper's modules at storey 7 and the same two slots on other storeys.
    """
    if not 1 <= storey <= STOREYS:
        raise ValueError(f"storey must be 1-{STOREYS}, got {storey}")
    installed = {(row, s) for row in ROW_Y for s in installed_slots}
    lifts = _lifts(storey, installed)
    current = [_module_id(storey, row, slot) for row, slot in PAPER_MODULES]
    return Site(
        name=f"Modular residential tower, {STOREYS} storeys, {FLATS_PER_FLOOR} flats a floor: "
        f"storey {storey} in progress",
        cranes=cranes(storey),
        obstacles=tuple(_building(storey, installed) + _site_objects()),
        modules=tuple(lifts),
        rules=Rules(),
        current_lifts=tuple(m for m in current if any(x.id == m for x in lifts)),
    )
