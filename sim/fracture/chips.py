"""Loose chips of debris as rigid bodies, advanced explicitly beside the implicit solve.

A failed tet that has come loose (all four faces separated, four nodes of its own; sim.fracture.edges)
has no more use for its elasticity: nothing can load it but its own inertia and the ground.
Inside the implicit solve such a chip is a stiff, very light body that turns by up to half a
radian a step when it lands, and Newton on that rotation (and on the contact set switching at
its corners) does not converge: on the full slab, once a few thousand chips land, steps took 17
Newton and ~6,000 CG iterations and still missed the tolerance. So a chip leaves the solve (its
nodes become RIGID, a Dirichlet condition there) and moves as a rigid body:

    v += g dt;  omega = I^-1 L;  c += v dt;  r_a = exp(omega dt) r_a      (L conserved in flight)

with the ground and the pieces handled first, by speculative sequential impulses at the four
corners (a corner may come down no faster than it reaches the surface within the step): no
restitution, Coulomb friction, no energy put in by position corrections. A corner that the
piece-contact search (sim.terms.contact.pieces) paired with a triangle of a piece at the step's start meets that
triangle as a moving plane: its normal held for the step, its point and velocity those of the
closest point after the solve. The pieces feel the chip through the same pair (its corner is a
moving Dirichlet node of their penalty), so chips no longer pass through pieces. A piece that a
constraint holds and another chip are met the same way (their pairs are kept for the chip's
corner though no node of theirs is free); another chip's plane stands still for the step (its
nodes are at rest within the solve), so two chips meet one-way each, corner against face, which
for two alike swaps their approach velocities. Each chip is one serial loop of its own, so the
result does not depend on the thread count."""
import numpy as np
import taichi as ti

from fissure.sim.model.body import FREE, RIGID, Body, fill_leading, leading
from fissure.sim.rigid import rotation

vec3 = ti.math.vec3
mat3 = ti.math.mat3
CONTACT_SWEEPS = 32  # sequential-impulse passes over the four corners (a chip resting on a face needs ~16)


@ti.data_oriented
class RigidChips:
    def __init__(self, body: Body):
        self.body = body
        m = body.tet_capacity
        self.tet = ti.field(ti.i32, m)
        self.v = ti.Vector.field(3, float, m)  # centre-of-mass velocity
        self.L = ti.Vector.field(3, float, m)  # angular momentum about the centre of mass
        n = body.node_capacity
        # a corner's plane of contact with a piece (sim.terms.contact.pieces.PieceContact.chip_corner_planes)
        self.has_plane = ti.field(ti.i32, n)
        self.plane_normal = ti.Vector.field(3, float, n)
        self.plane_gap = ti.field(float, n)  # the corner's gap to the plane now, past the pair's thickness
        self.plane_velocity = ti.Vector.field(3, float, n)
        self.n_chips = 0
        self.piece_friction = 0.0  # friction between pieces, which the chips' corners meet as planes

    def reset(self) -> None:
        self.n_chips = 0
        self.piece_friction = 0.0

    # -- state ----------------------------------------------------------------------------------
    @ti.func
    def centre_and_inertia(self, c):
        """Mass M, centre, corner offsets r_a and inertia tensor of chip c at the current x."""
        T = self.body.tets[self.tet[c]]
        M = 0.0
        centre = vec3(0.0)
        for a in ti.static(range(4)):
            M += self.body.mass[T[a]]
            centre += self.body.mass[T[a]] * self.body.x[T[a]]
        centre /= M
        r = ti.Matrix.zero(float, 4, 3)
        inertia = mat3(0.0)
        for a in ti.static(range(4)):
            ra = self.body.x[T[a]] - centre
            for k in ti.static(range(3)):
                r[a, k] = ra[k]
            inertia += self.body.mass[T[a]] * (ra.dot(ra) * ti.Matrix.identity(float, 3) - ra.outer_product(ra))
        return M, centre, r, inertia

    @ti.kernel
    def start(self, lo: ti.i32, hi: ti.i32):
        """Chips lo..hi-1 take their momentum from their nodes' velocities and leave the solve."""
        for c in range(lo, hi):
            T = self.body.tets[self.tet[c]]
            M, centre, r, _ = self.centre_and_inertia(c)
            p = vec3(0.0)
            L = vec3(0.0)
            for a in ti.static(range(4)):
                mv = self.body.mass[T[a]] * self.body.v[T[a]]
                p += mv
                L += vec3(r[a, 0], r[a, 1], r[a, 2]).cross(mv)
                self.body.bc[T[a]] = RIGID
            self.v[c] = p / M
            self.L[c] = L

    def add(self, tets: np.ndarray) -> None:
        """Make these loose tets rigid chips (their nodes must be theirs alone and free)."""
        k = len(tets)
        if k == 0:
            return
        lo = self.n_chips
        buf = self.tet.to_numpy()
        buf[lo:lo + k] = tets
        self.tet.from_numpy(buf)
        self.n_chips = lo + k
        self.start(lo, lo + k)

    def snapshot(self) -> dict:
        """The chips and their momenta (sim.world.checkpoint)."""
        return {"tet": leading(self.tet, self.n_chips), "v": leading(self.v, self.n_chips), "L": leading(self.L, self.n_chips)}

    def restore(self, state: dict) -> None:
        self.n_chips = len(state["tet"])
        for name in ("tet", "v", "L"):
            fill_leading(getattr(self, name), state[name], state[name].dtype)

    # -- motion ---------------------------------------------------------------------------------
    @ti.func
    def omega(self, c, inertia):
        return inertia.inverse() @ self.L[c]

    @ti.func
    def impulse_at(self, c, M, Iinv, ra, n, surface_velocity, gap_rate, friction, lam_n, lam_t):
        """Sequential impulse at one corner against a surface of normal n moving at
        surface_velocity, on its accumulated normal impulse lam_n >= 0 and tangential impulse
        lam_t (|lam_t| <= friction lam_n: Coulomb). The normal condition is speculative: the
        corner may approach the surface no faster than gap_rate = gap / dt, so it reaches it by
        the end of the step at the most, and no impulse acts on a corner that would not get
        there. Returns both impulses updated."""
        u = self.v[c] + (Iinv @ self.L[c]).cross(ra) - surface_velocity
        k_n = 1.0 / M + n.dot((Iinv @ ra.cross(n)).cross(ra))
        new_n = ti.max(lam_n - (u.dot(n) + gap_rate) / k_n, 0.0)
        ut = u - u.dot(n) * n
        speed = ut.norm()
        new_t = lam_t
        if speed > 0:
            t = ut / speed
            k_t = 1.0 / M + t.dot((Iinv @ ra.cross(t)).cross(ra))
            new_t = lam_t - ut / k_t
        limit = friction * new_n
        if new_t.norm() > limit:
            new_t *= limit / ti.max(new_t.norm(), 1e-300)
        J = (new_n - lam_n) * n + (new_t - lam_t)
        self.v[c] += J / M
        self.L[c] += ra.cross(J)
        return new_n, new_t

    @ti.func
    def _surface(self, kind: ti.template(), node, centre, ra, ground, height, friction, piece_friction):
        """(active, normal, velocity, gap, friction) of the surface a corner meets: kind 0 the
        ground, kind 1 the piece its pair found (sim.terms.contact.pieces.PieceContact.chip_corner_planes)."""
        active, n, surface_velocity, gap, mu = 0, vec3(0.0, 1.0, 0.0), vec3(0.0), 0.0, friction
        if ti.static(kind == 0):
            active, gap = ground, ti.max(centre[1] + ra[1] - height, 0.0)
        else:
            active, n, surface_velocity = self.has_plane[node], self.plane_normal[node], self.plane_velocity[node]
            gap, mu = ti.max(self.plane_gap[node], 0.0), piece_friction
        return active, n, surface_velocity, gap, mu

    @ti.func
    def contact_impulses(self, c, T, M, centre, r, inertia, dt, ground, height, friction, piece_friction):
        """Contact impulses at the four corners before the move (speculative contact): the
        ground's, and each paired corner's against its piece."""
        Iinv = inertia.inverse()
        lam_n = ti.Matrix.zero(float, 2, 4)  # ground, piece
        lam_t = ti.Matrix.zero(float, 8, 3)  # row 2a + kind: corner a's on the ground (0), on its piece (1)
        for _ in range(CONTACT_SWEEPS):
            for a in ti.static(range(4)):
                ra = vec3(r[a, 0], r[a, 1], r[a, 2])
                for kind in ti.static(range(2)):
                    active, n, surface_velocity, gap, mu = self._surface(kind, T[a], centre, ra, ground, height,
                                                                         friction, piece_friction)
                    if active != 0:
                        row = 2 * a + kind
                        lt = vec3(lam_t[row, 0], lam_t[row, 1], lam_t[row, 2])
                        ln, lt = self.impulse_at(c, M, Iinv, ra, n, surface_velocity, gap / dt, mu, lam_n[kind, a], lt)
                        lam_n[kind, a] = ln
                        for k in ti.static(range(3)):
                            lam_t[row, k] = lt[k]

    @ti.kernel
    def advance(self, n: ti.i32, dt: float, gx: float, gy: float, gz: float, ground: ti.i32, height: float,
                friction: float, piece_friction: float):
        """One explicit rigid step of chips 0..n-1, contact included; writes their nodes' x and v."""
        for c in range(n):
            T = self.body.tets[self.tet[c]]
            M, centre, r, inertia = self.centre_and_inertia(c)
            self.v[c] += dt * vec3(gx, gy, gz)
            self.contact_impulses(c, T, M, centre, r, inertia, dt, ground, height, friction, piece_friction)
            R = rotation(dt * self.omega(c, inertia))
            centre += dt * self.v[c]
            lowest = centre[1]
            for a in ti.static(range(4)):
                ra = R @ vec3(r[a, 0], r[a, 1], r[a, 2])
                for k in ti.static(range(3)):
                    r[a, k] = ra[k]
                lowest = ti.min(lowest, centre[1] + ra[1])
            if ground != 0 and lowest < height:
                centre[1] += height - lowest  # what the rotation's curvature leaves: O(|omega dt|^2 r)
            w = self.omega(c, R @ inertia @ R.transpose())
            for a in ti.static(range(4)):
                ra = vec3(r[a, 0], r[a, 1], r[a, 2])
                self.body.x[T[a]] = centre + ra
                self.body.v[T[a]] = self.v[c] + w.cross(ra)

    def clear_planes(self) -> None:
        self.has_plane.fill(0)

    def step(self, dt: float, gravity, ground) -> None:
        """Advance the chips by dt under gravity on the ground (sim.terms.registry.GroundSettings);
        planes of contact with pieces are those set since the last clear_planes, with
        `piece_friction` (sim.terms.contact.pieces.PieceContact.meet_chips)."""
        if self.n_chips == 0:
            return
        self.advance(self.n_chips, dt, gravity[0], gravity[1], gravity[2], int(ground.enabled), ground.height,
                     ground.friction, self.piece_friction)


def loose_chips(T: np.ndarray, bc: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """The candidate tets whose four nodes are free and used by no other tet."""
    if candidates.size == 0:
        return candidates
    uses = np.bincount(T.ravel(), minlength=len(bc))
    nodes = T[candidates]
    alone = (uses[nodes] == 1).all(axis=1) & (bc[nodes] == FREE).all(axis=1)
    return candidates[alone]
