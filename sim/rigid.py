"""Rigid rotations on the device, shared by the rigid chips of debris (sim.fracture.chips) and the
kinematic constraints that turn their nodes (sim.terms.inertia)."""
import taichi as ti


@ti.func
def rotation(w):
    """exp([w]x): the rotation by |w| radians about w / |w| (Rodrigues' rotation formula,
    R = I + sin(theta) K + (1 - cos(theta)) K^2)."""
    theta = w.norm()
    R = ti.Matrix.identity(float, 3)
    if theta > 0:
        k = w / theta
        K = ti.Matrix([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        R += ti.sin(theta) * K + (1.0 - ti.cos(theta)) * (K @ K)
    return R
