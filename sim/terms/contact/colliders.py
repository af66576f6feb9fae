"""Kinematic colliders: rigid shapes that move along a prescribed path and push the solids (a
wedge that splits a log, a hammer, an inclined board; sim.terms.contact.collider_spec declares
one). A node term of the implicit solve (sim.terms.contract) with the ground's formulation
(sim.terms.contact.penalty): a penalty on
each node's penetration into each collider, k_i = stiffness * max(GROUND_PENALTY m_i / dt^2,
ELASTIC_PENALTY E h) (E the stiffest material's Young's modulus, h the mean edge length: a node's
own elastic stiffness is about E h, and a collider that pushes into the solid, not just carries
its weight, must be stiffer than that to keep out of it), and the lagged friction potential on its slip relative to the collider over the step, in the tangent
plane of the contact it had at the end of the last step.

Shapes, in their local frame (rotated by `rotation`, centred on the path's point), solid inside:
    plane     the half-space y < 0 (a tilted plane: an incline)
    box       |x|, |y|, |z| < size / 2, its edges rounded by edge_radius
    sphere    |q| < size[0]
    cylinder  radius size[0], length size[1] along y
    wedge     a triangular prism along x (length size[0]), its edge at y = -size[1]/2, its back
              at y = +size[1]/2 with width size[2] along z: pointing down, it splits what it meets;
              its edges rounded by edge_radius
Each signed distance is convex and exact (the cylinder's inside its surface: the larger of the
radial and axial distances). Edges are rounded (the exact distance to the shape shrunk by the
radius, minus it) so that the contact normal turns smoothly around them: with sharp edges a node
under a wedge's edge flips from one face's push to the other's and Newton does not converge. Convexity gives the continuous collision check: along a
straight path the distance is a convex function of the path's fraction, so its minimum (found by
ternary search) tells whether a node's path would go deeper than PENETRATION_LIMIT element sizes,
and bisection finds where (path_limit). It caps every line-search step (max_step) and the
prediction each step starts from (clamp_prediction), so no node's own motion carries it through
a collider, however thin its edge. The colliders' motion is cut the same way: a step in which a
collider near the solids would move more than PENETRATION_LIMIT element sizes is solved as
sub-steps that each move it at most that far (substeps), so a fast hammer does not jump over
the nodes in its way either."""
import numpy as np
import taichi as ti

from fissure.sim.model.body import FREE, fill_leading, leading
from fissure.sim.terms.contact import penalty
from fissure.sim.terms.contact.collider_spec import MAX_COLLIDERS, SHAPES
from fissure.sim.terms.contact.penalty import ELASTIC_PENALTY
from fissure.sim.terms.contract import Term

vec3 = ti.math.vec3
mat3 = ti.math.mat3
PENETRATION_LIMIT = 0.25  # element sizes: no line-search step takes a node deeper than this
SEARCH_ITERS = 24  # ternary and bisection iterations of the collision check (range / 1.5^24 ~ 6e-5)


@ti.func
def _extrude(d2, n2, qx, half_length):
    """Exact distance and normal of a 2D section (distance d2, unit normal n2 in (y, z)) extruded
    along x over |x| < half_length."""
    w0, w1 = d2, ti.abs(qx) - half_length
    d = ti.min(ti.max(w0, w1), 0.0) + ti.sqrt(ti.max(w0, 0.0) ** 2 + ti.max(w1, 0.0) ** 2)
    along = vec3(ti.math.sign(qx), 0.0, 0.0)
    side = vec3(0.0, n2[0], n2[1])
    n = side
    if w0 > 0 and w1 > 0:
        n = (w0 * side + w1 * along).normalized()
    elif w1 > w0:
        n = along
    return d, n


@ti.func
def _rounded_box(q, half, r):
    """The box of half extents `half` with edges and corners rounded by r: the exact distance to
    the box shrunk by r, minus r (smooth wherever a node is less than r deep)."""
    e = ti.abs(q) - (half - r)
    outside = ti.max(e, 0.0)
    d = outside.norm() + ti.min(ti.max(e[0], ti.max(e[1], e[2])), 0.0) - r
    n = vec3(0.0, ti.math.sign(q[1]), 0.0)
    if outside.norm() > 0:
        n = vec3(ti.math.sign(q[0]) * outside[0], ti.math.sign(q[1]) * outside[1],
                 ti.math.sign(q[2]) * outside[2]).normalized()
    elif e[0] >= e[1] and e[0] >= e[2]:
        n = vec3(ti.math.sign(q[0]), 0.0, 0.0)
    elif e[2] >= e[1]:
        n = vec3(0.0, 0.0, ti.math.sign(q[2]))
    return d, n


@ti.func
def _segment(p, a, b):
    """(distance, unit direction from the closest point) of 2D point p to segment ab."""
    ab = b - a
    t = ti.math.clamp((p - a).dot(ab) / ab.dot(ab), 0.0, 1.0)
    v = p - (a + t * ab)
    dist = v.norm()
    unit = ti.math.vec2(1.0, 0.0)
    if dist > 0:
        unit = v / dist
    return dist, unit


@ti.func
def _cross(p, a, b):
    e = b - a
    v = p - a
    return e[0] * v[1] - e[1] * v[0]


@ti.func
def _rounded_wedge(q, s, r):
    """The wedge (module docstring) with its edges rounded by r: the exact distance to the wedge
    whose section is the triangle inset by r and whose length is shortened by 2 r, minus r."""
    h, w = s[1], s[2]
    tip, left, right = ti.math.vec2(-0.5 * h, 0.0), ti.math.vec2(0.5 * h, -0.5 * w), ti.math.vec2(0.5 * h, 0.5 * w)
    side = ti.sqrt(h * h + 0.25 * w * w)
    rho = 0.5 * w * h / (0.5 * w + side)  # inradius
    centre = ti.math.vec2(0.5 * h - rho, 0.0)  # incentre, on the axis rho below the back
    k = ti.max(rho - r, 1e-12) / rho  # the inset triangle: a homothety about the incentre
    tip, left, right = centre + k * (tip - centre), centre + k * (left - centre), centre + k * (right - centre)
    p = ti.math.vec2(q[1], q[2])
    d2, n2 = _segment(p, tip, left)
    d_b, n_b = _segment(p, left, right)
    if d_b < d2:
        d2, n2 = d_b, n_b
    d_c, n_c = _segment(p, right, tip)
    if d_c < d2:
        d2, n2 = d_c, n_c
    c1, c2, c3 = _cross(p, tip, left), _cross(p, left, right), _cross(p, right, tip)
    if (c1 >= 0 and c2 >= 0 and c3 >= 0) or (c1 <= 0 and c2 <= 0 and c3 <= 0):  # inside
        d2, n2 = -d2, -n2
    d, n = _extrude(d2, n2, q[0], 0.5 * s[0] - r)
    return d - r, n


@ti.data_oriented
class Colliders(Term):
    name = "colliders"

    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
        self.majorise = inertia.majorise_friction
        c = MAX_COLLIDERS
        self.count = ti.field(ti.i32, ())
        self.kind = ti.field(ti.i32, c)
        self.rotation = ti.Matrix.field(3, 3, float, c)  # local -> world
        self.center = ti.Vector.field(3, float, c)  # at the end of the step being solved
        self.shift = ti.Vector.field(3, float, c)  # its motion over that step
        self.size = ti.Vector.field(3, float, c)
        self.bound = ti.field(float, c)
        self.edge_radius = ti.field(float, c)
        self.friction = ti.field(float, c)
        self.stiffness = ti.field(float, c)
        self.depth_limit = ti.field(float, ())
        self.elastic_penalty = ti.field(float, ())  # ELASTIC_PENALTY E h
        # the deepest contact of each node at the end of the last step (friction's lagged data)
        self.contact = ti.field(ti.i32, body.node_capacity)
        self.normal_force = ti.field(float, body.node_capacity)
        self.normal = ti.Vector.field(3, float, body.node_capacity)
        self.colliders = []  # sim.terms.contact.collider_spec.Collider

    def configure(self, settings, scale) -> None:
        """`settings`: the scene's colliders (sim.terms.contact.collider_spec.Collider)."""
        self.load(settings, scale.length, scale.youngs_modulus)

    def begin_step(self, time: float, dt: float, n_nodes: int) -> None:
        """Pose the colliders at the step's end; no free node starts the solve inside one."""
        self.pose(time, dt)
        self.clamp_prediction(n_nodes)

    def load(self, colliders, length_scale: float, youngs_modulus: float = 0.0) -> None:
        """The run's colliders (at most MAX_COLLIDERS) for a mesh of that mean edge length and
        stiffest material; no contact history."""
        colliders = list(colliders)
        if len(colliders) > MAX_COLLIDERS:
            raise ValueError(f"{len(colliders)} colliders: at most {MAX_COLLIDERS}")
        self.colliders = colliders
        self.count[None] = len(colliders)
        for j, c in enumerate(colliders):
            self.kind[j] = SHAPES.index(c.shape)
            self.rotation[j] = c.rotation_matrix().tolist()
            self.size[j] = list(c.extent)
            self.bound[j] = min(c.bounding_radius(), 1e30)
            self.edge_radius[j] = c.edge_radius_for(length_scale)
            self.friction[j] = c.friction
            self.stiffness[j] = c.stiffness
        self.depth_limit[None] = PENETRATION_LIMIT * length_scale
        self.elastic_penalty[None] = ELASTIC_PENALTY * youngs_modulus * length_scale
        self.contact.fill(-1)
        self.normal_force.fill(0.0)
        self.normal.fill(0.0)
        self.pose(0.0, 0.0)

    CONTACT_STATE = ("contact", "normal_force", "normal")

    def snapshot(self) -> dict:
        """Each node's contact at the end of the last step: friction's lagged data (sim.world.checkpoint)."""
        return {name: leading(getattr(self, name), self.body.n_nodes) for name in self.CONTACT_STATE}

    def restore(self, state: dict) -> None:
        for name in self.CONTACT_STATE:  # past the nodes, as load() left them: nodes split later start there
            fill_leading(getattr(self, name), state[name], state[name].dtype, rest=-1 if name == "contact" else 0)

    def pose(self, time: float, dt: float) -> None:
        """Place the colliders for the (sub)step from `time` to `time + dt`."""
        for j, c in enumerate(self.colliders):
            end = c.center_at(time + dt)
            self.center[j] = end.tolist()
            self.shift[j] = (end - c.center_at(time)).tolist()

    # -- geometry --------------------------------------------------------------------------------
    @ti.func
    def distance(self, c, p):
        """(signed distance, outward unit normal in world space) of point p to collider c."""
        R = self.rotation[c]
        q = R.transpose() @ (p - self.center[c])
        s = self.size[c]
        kind = self.kind[c]
        d = 0.0
        n = vec3(0.0, 1.0, 0.0)
        if kind == 0:  # plane
            d = q[1]
        elif kind == 1:  # box, edges rounded
            d, n = _rounded_box(q, 0.5 * s, self.edge_radius[c])
        elif kind == 2:  # sphere
            r = q.norm()
            d = r - s[0]
            if r > 0:
                n = q / r
        elif kind == 3:  # cylinder along y
            rho = ti.sqrt(q[0] * q[0] + q[2] * q[2])
            d = rho - s[0]
            if rho > 0:
                n = vec3(q[0] / rho, 0.0, q[2] / rho)
            axial = ti.abs(q[1]) - 0.5 * s[1]
            if axial > d:
                d = axial
                n = vec3(0.0, ti.math.sign(q[1]), 0.0)
        else:  # wedge, edges rounded
            d, n = _rounded_wedge(q, s, self.edge_radius[c])
        return d, R @ n

    @ti.func
    def _penalty(self, c, i):
        dt = self.dt[None]
        return self.stiffness[c] * ti.max(penalty.GROUND_PENALTY * self.body.mass[i] / (dt * dt), self.elastic_penalty[None])

    @ti.func
    def _friction(self, i):
        """(slip u in the lagged tangent plane, friction * lambda, the lagged normal)."""
        c = self.contact[i]
        u = vec3(0.0)
        w = 0.0
        n = vec3(0.0, 1.0, 0.0)
        if c >= 0 and c < self.count[None]:
            n = self.normal[i]
            rel = self.body.x[i] - self.body.x_prev[i] - self.shift[c]
            u = rel - rel.dot(n) * n
            w = self.friction[c] * self.normal_force[i]
        return u, w, n

    # -- node term -------------------------------------------------------------------------------
    @ti.func
    def energy(self, i):
        e = 0.0
        for c in range(self.count[None]):
            d, _n = self.distance(c, self.body.x[i])
            if d < 0:
                e += 0.5 * self._penalty(c, i) * d * d
        u, w, _n = self._friction(i)
        return e + penalty.friction_energy(u, w, penalty.FRICTION_SLIP_VELOCITY * self.dt[None])

    @ti.func
    def gradient(self, i):
        g = vec3(0.0)
        for c in range(self.count[None]):
            d, n = self.distance(c, self.body.x[i])
            if d < 0:
                g += self._penalty(c, i) * d * n
        u, w, _n = self._friction(i)
        return g + penalty.friction_gradient(u, w, penalty.FRICTION_SLIP_VELOCITY * self.dt[None])

    @ti.func
    def block(self, i):
        """Penalty k n n^T (the curvature term dropped: Gauss-Newton, PSD) plus friction's."""
        K = mat3(0.0)
        for c in range(self.count[None]):
            d, n = self.distance(c, self.body.x[i])
            if d < 0:
                K += self._penalty(c, i) * n.outer_product(n)
        u, w, n = self._friction(i)
        return K + penalty.friction_hessian(u, n, w, penalty.FRICTION_SLIP_VELOCITY * self.dt[None],
                                          self.majorise[None] != 0)

    @ti.func
    def product(self, i, v):
        return self.block(i) @ v

    @ti.func
    def finish_velocity(self, i, v):
        """After a step: the node's deepest contact, its normal force and normal, for friction."""
        best = -1
        depth = 0.0
        normal = vec3(0.0, 1.0, 0.0)
        force = 0.0
        for c in range(self.count[None]):
            d, n = self.distance(c, self.body.x[i])
            if d < depth:
                best, depth, normal = c, d, n
                force = -self._penalty(c, i) * d
        self.contact[i] = best
        self.normal_force[i] = force
        self.normal[i] = normal
        return v

    @ti.func
    def path_limit(self, x, dx):
        """The largest fraction of the straight path x -> x + dx that goes no deeper than
        max(the depth at x, depth_limit) into any collider (module docstring)."""
        cap = 1.0
        reach = dx.norm()
        for c in range(self.count[None]):
            if (x + 0.5 * dx - self.center[c]).norm() <= self.bound[c] + 0.5 * reach + self.depth_limit[None]:
                cap = ti.min(cap, self._collider_path_limit(c, x, dx))
        return cap

    @ti.func
    def _collider_path_limit(self, c, x, dx):
        """path_limit for one collider: the distance at the path's start, a ternary search for its
        deepest point, the distance there and at the end, then bisection for where it reaches the
        floor. All the probes share one call of `distance` (a runtime loop over them), so its
        code is compiled once: seven inlined copies were most of the compile time of every kernel
        that checks a path."""
        cap = 1.0
        floor = 0.0
        lo, hi = 0.0, 1.0
        a, b, da = 0.0, 0.0, 0.0
        deepest, dmin = 0.0, 0.0
        bisecting = False
        for probe in range(3 * SEARCH_ITERS + 3):
            t = 0.0  # probe 0: the path's start
            if 0 < probe <= 2 * SEARCH_ITERS:  # ternary search: the deepest point of the path
                if probe % 2 == 1:
                    a = lo + (hi - lo) / 3.0
                    b = hi - (hi - lo) / 3.0
                    t = a
                else:
                    t = b
            elif probe == 2 * SEARCH_ITERS + 1:
                deepest = 0.5 * (lo + hi)
                t = deepest
            elif probe == 2 * SEARCH_ITERS + 2:
                t = 1.0
            else:  # bisection: where the path reaches the floor
                t = 0.5 * (lo + hi)
            p = x
            if probe > 0:
                p = x + t * dx
            d, _n = self.distance(c, p)
            if probe == 0:
                floor = ti.min(d, -self.depth_limit[None])
            elif probe <= 2 * SEARCH_ITERS:
                if probe % 2 == 1:
                    da = d
                elif da < d:
                    hi = b
                else:
                    lo = a
            elif probe == 2 * SEARCH_ITERS + 1:
                dmin = d
            elif probe == 2 * SEARCH_ITERS + 2:
                if d < dmin:
                    deepest, dmin = 1.0, d
                if dmin < floor:
                    lo, hi = 0.0, deepest
                    bisecting = True
                else:
                    break
            elif d < floor:
                hi = t
            else:
                lo = t
        if bisecting:
            cap = lo
        return cap

    @ti.func
    def max_step(self, i, dx):
        return self.path_limit(self.body.x[i], dx)

    @ti.kernel
    def clamp_prediction(self, n: ti.i32):
        """Free nodes start the solve no further along x_n -> x~ than path_limit allows."""
        for i in range(n):
            if self.count[None] > 0 and self.body.bc[i] == FREE:
                x0 = self.body.x_prev[i]
                dx = self.body.x[i] - x0
                self.body.x[i] = x0 + self.path_limit(x0, dx) * dx

    @ti.kernel
    def _clearance(self, n: ti.i32, c: ti.i32) -> float:
        """The smallest signed distance of any node to collider c (min is exact in any order)."""
        out = 1e30
        for i in range(n):
            d, _n = self.distance(c, self.body.x[i])
            ti.atomic_min(out, d)
        return out

    def substeps(self, n: int, time: float, dt: float) -> int:
        """How many sub-steps the step from `time` needs so that no collider near the solids
        moves more than depth_limit in one (module docstring)."""
        worst = 1
        limit = self.depth_limit[None]
        for j, c in enumerate(self.colliders):
            move = float(np.linalg.norm(c.center_at(time + dt) - c.center_at(time)))
            if move > limit:
                self.pose(time, 0.0)
                if self._clearance(n, j) < move + limit:
                    worst = max(worst, int(np.ceil(move / limit)))
        return worst
