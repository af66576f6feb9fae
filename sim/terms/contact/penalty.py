"""The penalty contact formulation that the ground (sim.terms.contact.ground), the kinematic
colliders (sim.terms.contact.colliders) and contact between pieces (sim.terms.contact.pieces)
share: the scales of the penalty stiffness and the lagged friction potential.

Penalty: a contact of node i is stiff enough for both of the things that press it: its inertia,
GROUND_PENALTY m_i / dt^2 (a node resting on the ground then sinks g dt^2 / GROUND_PENALTY), and,
where a contact pushes into the solid rather than carrying its weight, the solid's own stiffness
about a node, ELASTIC_PENALTY E h (E the stiffest material's Young's modulus, h the mean edge
length).

Friction (the lagged friction potential of Li et al. 2020, "Incremental Potential Contact", eq. 15):
    D_i(x) = friction * lambda_i * eps * f0(|u_i| / eps),   u_i = tangential part of x_i - x_i^n,
with lambda_i the normal force of node i at the end of the last step (held fixed within the
step, so D is a potential the line search can use; a force, not a penetration, so a step redone
as sub-steps with their stiffer penalty does not multiply it), eps = FRICTION_SLIP_VELOCITY * dt,
and f0 the C1 smoothing of |y| (f0(y) = y for y >= 1, -y^3/3 + y^2 + 1/3 below): Coulomb's law
with kinetic friction for slips above eps per step and a stiff static regime below, where a node
can creep at most FRICTION_SLIP_VELOCITY."""
import taichi as ti

mat3 = ti.math.mat3
GROUND_PENALTY = 100.0
ELASTIC_PENALTY = 1.0
FRICTION_SLIP_VELOCITY = 1e-3  # m/s: below it friction is static (smoothed)


@ti.func
def friction_energy(u, w, eps):
    """w eps f0(|u| / eps) for the tangential slip u, w = friction * lambda."""
    y = u.norm() / eps
    f0 = y
    if y < 1.0:
        f0 = -y * y * y / 3.0 + y * y + 1.0 / 3.0
    return w * eps * f0


@ti.func
def _force_factor(y):
    """f0'(y) / y (finite at 0: the static regime's stiffness)."""
    r = 2.0 - y
    if y >= 1.0:
        r = 1.0 / y
    return r


@ti.func
def friction_gradient(u, w, eps):
    return w / eps * _force_factor(u.norm() / eps) * u


@ti.func
def friction_hessian(u, n, w, eps, majorise):
    """The friction potential's curvature for Newton (`majorise`, runtime, as a solve uses it):
    w/eps f1(y)/y P in the tangent plane P = I - n n^T of the unit normal n (y = |u| / eps,
    f1 = f0'), the exact curvature across the slip and more than the exact one (f1', 0 when
    kinetic) along it. It is the quadratic that majorises D about u (iteratively reweighted least
    squares: f1(y)/y falls with y), so a Newton step does not carry a sliding node past the point
    where it stops: with the exact curvature, zero along the slip, the steps of a node coming to
    rest swing it back and forth across the static regime, eps = FRICTION_SLIP_VELOCITY dt wide,
    far below the Newton tolerance, and Newton does not converge. Without `majorise`: the exact
    Hessian w/eps [f1/y (P - uu^T) + f1' uu^T] (u-hat = u / |u|; finite-difference tests)."""
    K = mat3(0.0)
    if w > 0:
        y = u.norm() / eps
        P = ti.Matrix.identity(float, 3) - n.outer_product(n)
        K = w / eps * _force_factor(y) * P
        if not majorise and y > 0:
            uhat = u / u.norm()
            along = 0.0  # f1'(y)
            if y < 1.0:
                along = 2.0 - 2.0 * y
            K += w / eps * (along - _force_factor(y)) * uhat.outer_product(uhat)
    return K
