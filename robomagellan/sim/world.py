"""The physical world: a pymunk space with the site's obstacles, the cones, people and the robot.

Top-down 2-D physics, as in pymunk's ``tank.py``: there is no gravity, so
ground friction is modelled with constraints of bounded force. The robot is
dragged by a kinematic *drive body* through two pivot joints at its left and
right contact lines; each joint matches the velocity the wheels want at that
side - forward at the wheels' ground speed, sideways zero - with at most the
force the tyres' friction can give (``traction * m g / 2``). So the robot
accelerates as its motors do, cannot slide sideways unless pushed harder than
its tyres hold, and when it hits a wall the contact wins: it stops, and its
wheels slip (the encoders keep counting). Cones are light bodies held by the
same kind of friction joints; they slide when pushed and are marked knocked
over when a hit sends them faster than an 18-inch cone can take without
tipping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk

from .course import CONE_BASE, CONE_HEIGHT, ConeSpec, Course, MoverSpec, ObstacleSpec
from ..robot.profile import RobotProfile

G = 9.81
CAT_ROBOT = 0b1
CAT_WORLD = 0b10
ALL = pymunk.ShapeFilter.ALL_MASKS()
#: what the sonars (and other rays) see: everything but the robot itself
RAY_FILTER = pymunk.ShapeFilter(mask=ALL ^ CAT_ROBOT)
#: a body's setters, called directly (see World.step)
_SET_POSITION = pymunk.Body.position.fset
_SET_ANGLE = pymunk.Body.angle.fset
_SET_VELOCITY = pymunk.Body.velocity.fset
_SET_ANGULAR_VELOCITY = pymunk.Body.angular_velocity.fset

ROBOT, BUMPER, MAP, OBSTACLE, CONE, MOVER = range(1, 7)
KIND_NAMES = {MAP: "map", OBSTACLE: "obstacle", CONE: "cone", MOVER: "mover"}

CONE_MASS = 1.0  # kg: a light 18-inch cone
CONE_FRICTION = 0.5  # cone base on asphalt / grass
MOVED_THRESHOLD = 0.05  # m: a cone displaced more than this counts as moved


def tip_speed(base: float = CONE_BASE, height: float = CONE_HEIGHT) -> float:
    """Speed (m/s) at which a cone has the kinetic energy to tip over its base edge.

    Tipping raises the centre of mass (a third of the height up) from
    ``h/3`` to the distance between it and the base edge; the cone goes over
    when its kinetic energy after a hit exceeds that potential energy.
    """
    zc, r = height / 3.0, base / 2.0
    return math.sqrt(2.0 * G * (math.hypot(r, zc) - zc))


#: s clear of a thing after which touching it again is a new contact (shorter: the same push going on)
REJOIN_S = 0.5


@dataclass
class Contact:
    """The robot started touching something (ground truth, for tests and the report): one per contact event."""

    time: float
    x: float
    y: float
    what: str  # "map", "obstacle:<name>", "cone:<name>", "mover:<name>", "map boundary"
    part: str  # "bumper" or "body"
    speed: float  # robot speed (m/s) at the moment of contact

    @property
    def is_collision(self) -> bool:
        """Touching a cone is the goal; anything else is a collision."""
        return not self.what.startswith("cone:")


@dataclass
class ConeState:
    spec: ConeSpec
    body: pymunk.Body
    shape: pymunk.Shape
    touched_at: float | None = None
    touched_by: str | None = None
    max_displacement: float = 0.0
    knocked_over: bool = False
    knocked_at: float | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def moved(self) -> bool:
        return self.max_displacement > MOVED_THRESHOLD

    @property
    def position(self) -> tuple[float, float]:
        p = self.body.position
        return float(p.x), float(p.y)


@dataclass
class MoverState:
    """Someone walking a polyline back and forth; a kinematic body that pushes what it meets."""

    spec: MoverSpec
    body: pymunk.Body
    target: int = 1  # index of the vertex walked toward
    direction: int = 1
    arrive_at: float = -1.0  # world time of reaching it

    @property
    def position(self) -> tuple[float, float]:
        p = self.body.position
        return float(p.x), float(p.y)

    def steer(self, now: float) -> None:
        """At each vertex, turn toward the next one (back along the path at its ends)."""
        if now < self.arrive_at:
            return
        path = self.spec.path
        if self.arrive_at >= 0.0:  # arrived: snap onto the vertex, pick the next
            self.body.position = path[self.target]
            if not 0 <= self.target + self.direction < len(path):
                self.direction = -self.direction
            self.target += self.direction
        (x0, y0), (x1, y1) = self.position, path[self.target]
        dist = math.hypot(x1 - x0, y1 - y0)
        speed = self.spec.speed
        self.body.velocity = ((x1 - x0) / dist * speed, (y1 - y0) / dist * speed) if dist > 0 else (0.0, 0.0)
        self.body.angle = math.atan2(y1 - y0, x1 - x0)
        self.arrive_at = now + dist / speed


@dataclass
class RobotBody:
    body: pymunk.Body
    hull: pymunk.Shape
    bumper: pymunk.Shape
    drive: pymunk.Body  # kinematic: carries the wheels' velocity field
    joints: tuple[pymunk.PivotJoint, pymunk.PivotJoint]
    half_track: float  # true effective half track, m


@dataclass
class World:
    """The pymunk space of one course, and its ground-truth bookkeeping."""

    course: Course
    profile: RobotProfile
    space: pymunk.Space = field(init=False)
    robot: RobotBody = field(init=False)
    cones: list[ConeState] = field(default_factory=list)
    movers: list[MoverState] = field(default_factory=list)
    contacts: list[Contact] = field(default_factory=list)
    #: the runtime clock's time the world has been stepped to (it keeps no clock of its own: see ``step``)
    time: float = 0.0
    distance: float = 0.0
    bumper_touching: int = 0

    def __post_init__(self) -> None:
        self.space = pymunk.Space()
        self.space.iterations = 12
        self._labels: dict[pymunk.Shape, str] = {}
        self.outline_count = self._add_map()
        for spec in self.course.obstacles:
            self._add_obstacle(spec)
        for spec in self.course.cones:
            self._add_cone(spec)
        for spec in self.course.movers:
            self._add_mover(spec)
        self._add_robot()
        self.space.on_collision(ROBOT, None, begin=self._begin, separate=self._separate, data="body")
        self.space.on_collision(BUMPER, None, begin=self._begin, separate=self._separate, data="bumper")
        #: what the robot touches now (label -> shape pairs in contact), and since when each thing is clear
        self._touching: dict[str, int] = {}
        self._clear_since: dict[str, float] = {}
        self.space.on_collision(CONE, None, begin=self._cone_hit)
        #: cones recently hit (by anything), checked each step until they settle: cone -> watch until
        self._watched: dict[int, float] = {}

    # Building ----------------------------------------------------------------

    def _static(self, shape: pymunk.Shape, kind: int, label: str) -> None:
        shape.collision_type = kind
        shape.friction = 0.6
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(categories=CAT_WORLD)
        self._labels[shape] = label
        self.space.add(shape)

    def _add_map(self) -> int:
        site = self.course.site
        r = site.costmap.resolution / 2.0
        static = self.space.static_body
        outlines = site.obstacle_outlines()
        for poly in outlines:
            pts = [tuple(p) for p in poly]
            if len(pts) == 1:
                self._static(pymunk.Circle(static, r * 1.2, pts[0]), MAP, "map")
                continue
            closed = pts + [pts[0]] if len(pts) > 2 else pts
            for a, b in zip(closed, closed[1:]):
                self._static(pymunk.Segment(static, a, b, r), MAP, "map")
        # The map's edge: off the map is impassable for the planner, so it is a wall here.
        corners = list(site.costmap.image_corners_map().values())
        bl, br, tl, tr = corners
        for a, b in ((bl, br), (br, tr), (tr, tl), (tl, bl)):
            self._static(pymunk.Segment(static, a, b, 0.05), MAP, "map boundary")
        return len(outlines)

    def _add_obstacle(self, spec: ObstacleSpec) -> None:
        static = self.space.static_body
        x, y = spec.place.x, spec.place.y
        if spec.shape == "cylinder":
            shape = pymunk.Circle(static, spec.length / 2, (x, y))
        else:
            c, s = math.cos(spec.theta), math.sin(spec.theta)
            hl, hw = spec.length / 2, spec.width / 2
            pts = [(x + c * u - s * v, y + s * u + c * v) for u, v in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))]
            shape = pymunk.Poly(static, pts)
        self._static(shape, OBSTACLE, f"obstacle:{spec.name}")

    def _ground_friction(self, body: pymunk.Body, mass: float, mu: float, radius: float) -> None:
        """tank.py's trick: joints to the static body with bounded force act as ground friction."""
        pivot = pymunk.PivotJoint(self.space.static_body, body, (0, 0), (0, 0))
        pivot.max_bias = 0.0
        pivot.max_force = mu * mass * G
        gear = pymunk.GearJoint(self.space.static_body, body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = mu * mass * G * radius
        self.space.add(pivot, gear)

    def _add_cone(self, spec: ConeSpec) -> None:
        base = spec.form.base
        moment = pymunk.moment_for_box(CONE_MASS, (base, base))
        body = pymunk.Body(CONE_MASS, moment)
        body.position = (spec.place.x, spec.place.y)
        shape = pymunk.Poly.create_box(body, (base, base), 0.005)
        shape.collision_type = CONE
        shape.friction = 0.5
        shape.elasticity = 0.1
        shape.filter = pymunk.ShapeFilter(categories=CAT_WORLD)
        self._labels[shape] = f"cone:{spec.name}"
        self.space.add(body, shape)
        self._ground_friction(body, CONE_MASS, CONE_FRICTION, base / 2)
        self.cones.append(ConeState(spec, body, shape))

    def _add_mover(self, spec: MoverSpec) -> None:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = spec.path[0]
        shape = pymunk.Circle(body, spec.radius)
        shape.collision_type = MOVER
        shape.friction = 0.5
        shape.filter = pymunk.ShapeFilter(categories=CAT_WORLD)
        self._labels[shape] = f"mover:{spec.name}"
        self.space.add(body, shape)
        self.movers.append(MoverState(spec, body))

    def _add_robot(self) -> None:
        p = self.profile
        body = pymunk.Body(p.mass, p.inertia)
        start = self.course.start
        body.position = (start.place.x, start.place.y)
        body.angle = start.theta
        hull = pymunk.Poly(body, _box(-p.length / 2, p.length / 2 - p.bumper_depth, p.width / 2), radius=0.005)
        bumper = pymunk.Poly(body, _box(p.length / 2 - p.bumper_depth, p.length / 2, p.width / 2 * 0.95), radius=0.005)
        for shape, kind in ((hull, ROBOT), (bumper, BUMPER)):
            shape.collision_type = kind
            shape.friction = 0.4
            shape.elasticity = 0.0
            shape.filter = pymunk.ShapeFilter(categories=CAT_ROBOT)
        drive = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        drive.position, drive.angle = body.position, body.angle
        half = p.true_track_width / 2
        side_force = p.traction * p.mass * G / 2
        joints = []
        for side in (1.0, -1.0):  # left, right
            j = pymunk.PivotJoint(drive, body, (0.0, side * half), (0.0, side * half))
            j.max_bias = 0.0  # match velocities only: this is friction, not a position lock
            j.max_force = side_force
            j.collide_bodies = False
            joints.append(j)
        self.space.add(body, hull, bumper, drive, *joints)
        self.robot = RobotBody(body, hull, bumper, drive, (joints[0], joints[1]), half)

    # Collisions --------------------------------------------------------------

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, part: str) -> None:
        """One contact EVENT per thing touched: a push lasting many steps is one contact, however often its
        shape pairs part and touch again (a walker leaning on the robot, a side grinding along a wall: the
        contact points jitter apart for a step). Touching the same thing again after ``REJOIN_S`` clear of
        it is a new contact."""
        ours, other = arbiter.shapes
        if ours.body is not self.robot.body:
            ours, other = other, ours
        label = self._labels.get(other, "unknown")
        if part == "bumper":
            self.bumper_touching += 1
        ongoing = self._touching.get(label, 0) > 0 or self.time - self._clear_since.get(label, -math.inf) < REJOIN_S
        self._touching[label] = self._touching.get(label, 0) + 1
        if ongoing:
            return
        points = arbiter.contact_point_set.points
        x, y = (points[0].point_a.x, points[0].point_a.y) if points else tuple(self.robot.body.position)
        speed = float(self.robot.body.velocity.length)
        self.contacts.append(Contact(self.time, float(x), float(y), label, part, speed))
        if label.startswith("cone:"):
            cone = next(c for c in self.cones if c.shape is other)
            if cone.touched_at is None:
                cone.touched_at, cone.touched_by = self.time, part

    def _cone_hit(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        for shape in arbiter.shapes:
            for k, cone in enumerate(self.cones):
                if cone.shape is shape:
                    self._watched[k] = self.time + 2.0

    def _separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, part: str) -> None:
        if part == "bumper":
            self.bumper_touching = max(0, self.bumper_touching - 1)
        ours, other = arbiter.shapes
        if ours.body is not self.robot.body:
            ours, other = other, ours
        label = self._labels.get(other, "unknown")
        self._touching[label] = max(0, self._touching.get(label, 0) - 1)
        if self._touching[label] == 0:
            self._clear_since[label] = self.time

    @property
    def bumper_pressed(self) -> bool:
        return self.bumper_touching > 0

    # Stepping ----------------------------------------------------------------

    def step(self, now: float, dt: float, left: float, right: float, drift: tuple[float, float] = (0.0, 0.0)) -> None:
        """Advance from ``now`` by ``dt`` with the wheels wanting ground speeds ``left`` / ``right`` (m/s).

        ``now`` is the runtime clock's (the one clock of a run): people walk,
        contacts and touches are stamped, on it. ``drift`` (m/s, world frame)
        moves the ground under the tyres: a push the wheels do not see
        (``SimBackend.push``).
        """
        self.time = now
        for mover in self.movers:
            mover.steer(now)
        body, drive = self.robot.body, self.robot.drive
        v = 0.5 * (left + right)
        w = (right - left) / (2.0 * self.robot.half_track)
        before, angle = body.position, body.angle
        # The drive body rides with the robot: its joints only match velocities. (Set through the
        # properties' setters: the same calls as ``drive.position = ...`` without pymunk's
        # attribute hook in front of each, four per physics step.)
        _SET_POSITION(drive, before)
        _SET_ANGLE(drive, angle)
        _SET_VELOCITY(drive, (v * math.cos(angle) + drift[0], v * math.sin(angle) + drift[1]))
        _SET_ANGULAR_VELOCITY(drive, w)
        self.space.step(dt)
        self.time = now + dt
        after = body.position
        self.distance += math.hypot(after.x - before.x, after.y - before.y)
        if self._watched:
            self._watch_cones()

    def _watch_cones(self) -> None:
        """How far the cones hit lately have moved, and whether they went over."""
        for k, until in list(self._watched.items()):
            cone = self.cones[k]
            x, y = cone.position
            cone.max_displacement = max(cone.max_displacement, math.hypot(x - cone.spec.place.x, y - cone.spec.place.y))
            if not cone.knocked_over and cone.body.velocity.length > tip_speed(cone.spec.form.base,
                                                                               cone.spec.form.height):
                cone.knocked_over, cone.knocked_at = True, self.time
            if self.time > until:
                del self._watched[k]

    # Reading -----------------------------------------------------------------

    def pose(self) -> tuple[float, float, float]:
        b = self.robot.body
        position = b.position
        return float(position.x), float(position.y), _wrap(float(b.angle))

    def heading(self) -> float:
        """The third of :meth:`pose`, without reading the position."""
        return _wrap(float(self.robot.body.angle))

    def body_twist(self) -> tuple[float, float, float]:
        """(forward, lateral, yaw rate) of the robot, in its own frame."""
        b = self.robot.body
        vx, vy = b.velocity
        # Vec2d.rotated(-angle)'s arithmetic, on the floats
        turn = -b.angle
        c, s = math.cos(turn), math.sin(turn)
        return vx * c - vy * s, vx * s + vy * c, b.angular_velocity

    def to_world(self, x: float, y: float) -> tuple[float, float]:
        p = self.robot.body.local_to_world((x, y))
        return float(p.x), float(p.y)

    def overlapping_robot(self) -> list[str]:
        """What the robot's body or bumper overlaps now (labels, e.g. ``cone:final``)."""
        body = self.robot.body
        found = []
        for shape in (self.robot.hull, self.robot.bumper):
            for info in self.space.shape_query(shape):
                if info.shape is not None and info.shape.body is not body and info.shape.body is not self.robot.drive:
                    found.append(self._labels.get(info.shape, "unknown"))
        return found

    def clearance(self, point: tuple[float, float], radius: float) -> float:
        """Distance from ``point`` to the nearest thing but the robot, or ``inf`` beyond ``radius``."""
        hit = self.space.point_query_nearest(point, radius, RAY_FILTER)
        return math.inf if hit is None else float(hit.distance)

    def raycast(self, origin: tuple[float, float], angles: np.ndarray, max_range: float):
        """Distances and incidence angles of the first hits along rays (``inf`` where nothing)."""
        hits = self.raycast_hits(origin, angles, max_range)
        if hits is None:
            return np.full(len(angles), math.inf), np.zeros(len(angles))
        return hits

    def raycast_hits(self, origin: tuple[float, float], angles, max_range: float):
        """:meth:`raycast`, or ``None`` when no ray hits anything.

        Most beams are empty (a sonar facing open ground): one bounding-box
        query settles that before any ray is cast. A ray can only hit a shape
        whose bounding box meets a box around the ray, so skipping the rays
        when no shape's box meets one around them all changes nothing. That
        box is the one around the circular sector the rays sweep (from the
        smallest angle to the largest): its corner rays and the compass
        points between them, a few cosines instead of one per ray.
        """
        ox, oy = origin
        lo, hi = min(angles), max(angles)
        if hi - lo < _TWO_PI:
            cl, sl, ch, sh = math.cos(lo), math.sin(lo), math.cos(hi), math.sin(hi)
            x0, x1 = (cl, ch) if cl < ch else (ch, cl)
            y0, y1 = (sl, sh) if sl < sh else (sh, sl)
            width = hi - lo
            # A compass point inside the sector is an extreme of it: east, north, west, south.
            if (0.0 - lo) % _TWO_PI <= width:
                x1 = 1.0
            if (_HALF_PI - lo) % _TWO_PI <= width:
                y1 = 1.0
            if (math.pi - lo) % _TWO_PI <= width:
                x0 = -1.0
            if (-_HALF_PI - lo) % _TWO_PI <= width:
                y0 = -1.0
            x0, x1, y0, y1 = min(x0, 0.0), max(x1, 0.0), min(y0, 0.0), max(y1, 0.0)  # the origin
        else:
            x0 = y0 = -1.0
            x1 = y1 = 1.0
        margin = 1e-6 * (1.0 + max_range)
        box = pymunk.BB(ox + x0 * max_range - margin, oy + y0 * max_range - margin,
                        ox + x1 * max_range + margin, oy + y1 * max_range + margin)
        if not self.space.bb_query(box, RAY_FILTER):
            return None
        dist = np.full(len(angles), math.inf)
        incidence = np.zeros(len(angles))
        query = self.space.segment_query_first
        hit_any = False
        for k, a in enumerate(angles):
            dx, dy = math.cos(a), math.sin(a)
            hit = query((ox, oy), (ox + dx * max_range, oy + dy * max_range), 0.0, RAY_FILTER)
            if hit is not None:
                hit_any = True
                dist[k] = hit.alpha * max_range
                n = hit.normal
                incidence[k] = math.acos(max(-1.0, min(1.0, -(n.x * dx + n.y * dy))))
        return (dist, incidence) if hit_any else None


def _box(x0: float, x1: float, half_width: float) -> list[tuple[float, float]]:
    return [(x0, -half_width), (x1, -half_width), (x1, half_width), (x0, half_width)]


_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
