"""The site model: cranes, obstacles, modules and rules, all in SI units.

Files state degrees, tonnes, m/min and rpm (see ``liftpath.site.io``); these dataclasses hold
metres, radians, seconds and kilograms only. They are frozen: a Site is a value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


SHIELD_PRIORITIES = ("loaded", "lower", "id")
"""which crane keeps moving when the shield holds both: the one carrying a module, the one with
the lower jib, or the first in the site's list"""


@dataclass(frozen=True)
class ShieldRules:
    """The zones of the anti-collision shield (``liftpath.shield``, docs/shield.md)."""

    stop_margin_m: float = 0.0
    """clearance the predicted braking envelope keeps beyond the 0.6 m and 2 m rules (the stop
    zone's edge; 0: the rules themselves); the load inside its approach corridor keeps the
    corridor's own rule"""
    slow_down_m: float = 2.0
    """margin beyond the stop zone within which commands are scaled down (the slow-down zone)"""
    slow_down_speed: float = 0.3
    """fraction of each commanded speed that is left at the stop zone's edge"""
    priority: str = "loaded"
    """right of way when both cranes are held: one of ``SHIELD_PRIORITIES``"""
    back_off_steps: int = 6
    """control steps for which the other crane then backs off (its command reversed)"""


@dataclass(frozen=True)
class Rules:
    """Clearance rules (defaults from GB 5144-2006) and the set-down approach exemption."""

    min_clearance_m: float = 0.6
    """least distance between a crane or its load and buildings or site facilities"""
    min_crane_separation_m: float = 2.0
    """least distance between any two parts of two different cranes"""
    corridor_radius_m: float = 0.5
    """horizontal radius of the vertical approach corridor over a pick or place point"""
    corridor_height_m: float = 4.0
    """height of that corridor above the module's bottom at the pick or place pose"""
    corridor_clearance_m: float = 0.0
    """least load clearance inside the corridor (0 allows touching, never penetration)"""
    shield: ShieldRules = field(default_factory=ShieldRules)
    """the anti-collision shield's zones"""


@dataclass(frozen=True)
class CraneGeometry:
    """Sizes of the crane parts that become boxes (all metres)."""

    mast_width: float = 2.0
    jib_width: float = 1.6
    jib_depth: float = 2.0
    """height of the jib truss; the trolley runs on its bottom chord at ``jib_height``"""
    counterweight_drop: float = 2.5
    """how far the counterweight hangs below the jib's bottom chord"""
    trolley_length: float = 2.0
    trolley_height: float = 1.0
    hook_block_height: float = 1.2
    rigging_height: float = 2.0
    """slings and spreader between the hook point and the top of the load"""


@dataclass(frozen=True)
class Crane:
    """A flat-top tower crane. Its configuration is q = (slew, trolley radius, hook depth)."""

    id: str
    base: Vec2
    jib_height: float
    """z of the jib's bottom chord; the hook hangs ``hook depth`` below it"""
    jib_length: float
    counter_jib_length: float
    trolley_range: Vec2
    hook_range: Vec2
    max_speed: Vec3
    """slew [rad/s], trolley [m/s], hoist [m/s]"""
    max_accel: Vec3
    """slew [rad/s²], trolley [m/s²], hoist [m/s²]"""
    load_chart: tuple[Vec2, ...]
    """(radius [m], capacity [kg]) points, radius increasing; linear in between, 0 beyond"""
    start: Vec3
    """start configuration: slew [rad], trolley [m], hook depth [m]"""
    attach_distance: float = 0.5
    """d_on: the hook attaches a module when it is this close to the pick point [m]"""
    release_distance: float = 0.3
    """d_off: the hook releases a module when it is this close to the place point [m]"""
    geometry: CraneGeometry = field(default_factory=CraneGeometry)

    def capacity_kg(self, radius: float) -> float:
        """Rated load [kg] at a trolley radius, from the load chart (0 beyond its last point)."""
        radii, caps = np.array(self.load_chart, dtype=float).T
        if radius > radii[-1] + 1e-9:
            return 0.0
        return float(np.interp(radius, radii, caps))

    @property
    def top_z(self) -> float:
        """The highest point of the crane structure (flat top: the jib's top chord)."""
        return self.jib_height + self.geometry.jib_depth

    @property
    def bottom_of_slewing_part_z(self) -> float:
        """The lowest fixed point of the slewing part: trolley, counterweight or raised hook."""
        g = self.geometry
        return self.jib_height - max(g.trolley_height, g.counterweight_drop, self.hook_range[0])


@dataclass(frozen=True)
class Obstacle:
    """A vertically aligned oriented box (VA-OBB) that cranes and loads must keep clear of."""

    id: str
    kind: str
    """building, core, module, truck, site_object, ... (free text; colours the viewer)"""
    center: Vec3
    size: Vec3
    """full extents along the box's own x, y and z axes [m]"""
    yaw: float = 0.0
    """rotation of the box's x axis from world +x, counter-clockwise [rad]"""
    storey: int | None = None
    name: str | None = None
    ifc_class: str | None = None
    global_id: str | None = None


@dataclass(frozen=True)
class Pose:
    """Where a module stands: the centre of its bottom face and the heading of its long axis."""

    position: Vec3
    yaw: float = 0.0


@dataclass(frozen=True)
class Module:
    """A volumetric module to lift from its pick pose (a truck bay) to its place pose."""

    id: str
    size: Vec3
    """length (long axis), width, height [m]"""
    mass: float
    """[kg]"""
    pick: Pose
    place: Pose
    crane: str
    storey: int


@dataclass(frozen=True)
class Site:
    """A construction site: cranes, obstacles, the modules still to lift and the rules."""

    name: str
    cranes: tuple[Crane, ...]
    obstacles: tuple[Obstacle, ...] = ()
    modules: tuple[Module, ...] = ()
    rules: Rules = field(default_factory=Rules)
    current_lifts: tuple[str, ...] = ()
    """ids of the modules being lifted now, at most one per crane"""

    def crane(self, crane_id: str) -> Crane:
        """The crane with this id."""
        for crane in self.cranes:
            if crane.id == crane_id:
                return crane
        raise KeyError(crane_id)

    def module(self, module_id: str) -> Module:
        """The module with this id."""
        for module in self.modules:
            if module.id == str(module_id):
                return module
        raise KeyError(module_id)

    def crane_index(self, crane_id: str) -> int:
        """Position of a crane in ``cranes`` (the leading axis of every array)."""
        return [c.id for c in self.cranes].index(crane_id)
