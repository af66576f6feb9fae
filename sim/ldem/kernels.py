"""Taichi kernels of the LDEM explicit solver. All state lives in ndarrays passed as arguments, so
each kernel compiles once per precision, whatever the lattice size (no per-field recompiles).

One time step is two gathers: every node turns the displacements of the bars it owns (it is their
first end) into bar forces (bilinear law), then every node gathers the forces of all its bars in a
fixed order and advances by central differences. No float atomics, so runs are bit-reproducible.
The step is memory-bound, so the layouts are packed:

  bar_j[b]   = second node << 5 | bar type   (first node implicit: bars are sorted by it)  i32
  bar_s[b]   = (eps_p, kappa)  kappa = max(eps_p, largest tensile strain so far)          fp x 2
               (starting kappa at eps_p means elastic bars are never written)
  tab[t]     = (d0x, d0y, d0z, L0, E A, k_r)                                               fp x 6
  node_c[i]  = boundary class;  bc[c] = (free xyz, drive xyz, record)                      i32, fp x 7
               free = 1 for a free DOF, 0 for a held one whose displacement is drive * lambda(t);
               record = 1 where the reaction (and external work) is kept
  acc[i]     = (external work, damping work) since the last flush into f64 totals         fp x 2
"""
import math

import taichi as ti

PI = math.pi
TYPE_BITS = 5
TYPE_MASK = (1 << TYPE_BITS) - 1
ENERGY_BLOCK = 2048  # items per partial sum; partials are summed serially on the host
STEPS_PER_LAUNCH = 8


@ti.func
def load_lambda(t, rate, t_ramp):
    """Load parameter lambda(t) and its rate: the velocity rises as a half cosine over t_ramp
    (no velocity jump, so no stress wave of amplitude rho c v at the start), then stays `rate`."""
    lam = rate * t
    lam_dot = rate
    if t < t_ramp:
        lam = rate * (0.5 * t - t_ramp / (2.0 * PI) * ti.sin(PI * t / t_ramp))
        lam_dot = rate * 0.5 * (1.0 - ti.cos(PI * t / t_ramp))
    elif t_ramp > 0:
        lam = rate * (t - 0.5 * t_ramp)
    return lam, lam_dot


@ti.func
def step_scalars(t, dt, damping, rate, t_ramp, lam0):
    """The step's scalars in the working precision: lambda at t + dt, its rate at t + dt/2 (the
    central-difference velocity lives at half steps); t counts from the start of the current
    loading segment, which began at lambda = lam0. Time stays f64 so long runs keep dt exact."""
    lam64, _ = load_lambda(t + dt, rate, t_ramp)
    lam64 += lam0
    _, lam_dot64 = load_lambda(t + 0.5 * dt, rate, t_ramp)
    lam, lam_dot, dt_, damping_ = 0.0, 0.0, 0.0, 0.0  # literals take the default float type
    lam, lam_dot, dt_, damping_ = lam64, lam_dot64, dt, damping
    return lam, lam_dot, dt_, damping_


@ti.func
def bilinear_tension(eps, kappa, eps_p, k_r, ea):
    """Bar force of the bilinear law (Kosteski et al. 2024 eqs. 13-15, Fig. 1b) at strain eps, kappa = max(eps_p,
    largest tensile strain so far, eps): elastic up to eps_p, linear softening to zero at
    eps_r = k_r eps_p, secant unloading towards the origin, no tension past eps_r, linear elastic
    in compression always."""
    n = ea * eps
    if eps > 0 and kappa > eps_p:
        eps_r = k_r * eps_p
        n = 0.0
        if kappa < eps_r:
            n = ea * eps_p * (eps_r - kappa) / (eps_r - eps_p) * (eps / kappa)
    return n


@ti.func
def bar_strain(du, d0, L0):
    """Engineering strain (|d0 + du| - L0) / L0 written without cancellation, (2 d0.du + du.du) /
    (L0 (|d| + L0)), so f32 keeps its digits at the lattice's 1e-4 strains; also returns d, |d|."""
    d = d0 + du
    excess = 2.0 * d0.dot(du) + du.dot(du)  # |d|^2 - L0^2
    ell = ti.sqrt(L0 * L0 + excess)
    return excess / (L0 * (ell + L0)), d, ell


@ti.func
def own_bar_forces(i, u: ti.template(), own_ptr: ti.template(), bar_j: ti.template(), bar_s: ti.template(),
                   tab: ti.template(), force: ti.template()):
    """Forces of the bars whose first end is node i: force[b] = N d / |d| pulls node i along +d."""
    ui = u[i]
    for b in range(own_ptr[i], own_ptr[i + 1]):
        code = bar_j[b]
        t = tab[code & TYPE_MASK]
        d0 = ti.Vector([t[0], t[1], t[2]])
        eps, d, ell = bar_strain(u[code >> TYPE_BITS] - ui, d0, t[3])
        s = bar_s[b]
        kappa = s[1]
        if eps > kappa:
            kappa = eps
            bar_s[b][1] = eps
        force[b] = (bilinear_tension(eps, kappa, s[0], t[5], t[4]) / ti.max(ell, 1e-30)) * d


@ti.func
def node_update(i, force: ti.template(), own_ptr: ti.template(), in_ptr: ti.template(), in_bar: ti.template(),
                u: ti.template(), v: ti.template(), mass: ti.template(), node_c: ti.template(), bc: ti.template(),
                reac: ti.template(), acc: ti.template(), dt, damping, lam, lam_dot):
    """Gather the node's bar forces, then central differences with mass-proportional damping
    C = D_f M (Kosteski et al. 2024 eq. 11): v+ = ((1 - D dt/2) v- + dt f / m) / (1 + D dt/2). Held DOFs
    follow drive * lambda; their reaction R = m (v+ - v-)/dt + D m vbar - f is what the support
    supplies, and R . vbar dt the work it does."""
    f = ti.zero(force[0])
    for b in range(own_ptr[i], own_ptr[i + 1]):
        f += force[b]
    for c in range(in_ptr[i], in_ptr[i + 1]):
        f -= force[in_bar[c]]
    m = mass[i]
    k = bc[node_c[i]]
    free = ti.Vector([k[0], k[1], k[2]])
    drive = ti.Vector([k[3], k[4], k[5]])
    v_old = v[i]
    v_dyn = ((1.0 - 0.5 * damping * dt) * v_old + (dt / m) * f) / (1.0 + 0.5 * damping * dt)
    v_new = free * v_dyn + (1.0 - free) * drive * lam_dot
    u[i] = free * (u[i] + dt * v_new) + (1.0 - free) * drive * lam
    v[i] = v_new
    vbar = 0.5 * (v_old + v_new)
    a = acc[i]
    a[1] += dt * damping * m * vbar.dot(vbar)
    if k[6] > 0:
        r = (1.0 - free) * (m * (v_new - v_old) / dt + damping * m * vbar - f)
        reac[i] = r
        a[0] += dt * r.dot(vbar)
    acc[i] = a


@ti.kernel
def step_parallel(u: ti.types.ndarray(ndim=1), v: ti.types.ndarray(ndim=1), own_ptr: ti.types.ndarray(ndim=1),
                  bar_j: ti.types.ndarray(ndim=1), bar_s: ti.types.ndarray(ndim=1), tab: ti.types.ndarray(ndim=1),
                  force: ti.types.ndarray(ndim=1), in_ptr: ti.types.ndarray(ndim=1),
                  in_bar: ti.types.ndarray(ndim=1), mass: ti.types.ndarray(ndim=1),
                  node_c: ti.types.ndarray(ndim=1), bc: ti.types.ndarray(ndim=1), reac: ti.types.ndarray(ndim=1),
                  acc: ti.types.ndarray(ndim=1), step0: ti.i32, dt: ti.f64, damping: ti.f64, rate: ti.f64,
                  t_ramp: ti.f64, lam0: ti.f64, nsteps: ti.i32):
    """Up to STEPS_PER_LAUNCH time steps from step step0 of the loading segment, every loop parallel. The steps are unrolled so
    each loop stays top-level (only those run in parallel); steps past nsteps get empty ranges.
    One launch per STEPS_PER_LAUNCH steps keeps Python's per-launch cost off small lattices."""
    for s in ti.static(range(STEPS_PER_LAUNCH)):
        n_active = u.shape[0] if s < nsteps else 0
        for i in range(n_active):
            own_bar_forces(i, u, own_ptr, bar_j, bar_s, tab, force)
        lam, lam_dot, dt_, damping_ = step_scalars((step0 + s) * dt, dt, damping, rate, t_ramp, lam0)
        for i in range(n_active):
            node_update(i, force, own_ptr, in_ptr, in_bar, u, v, mass, node_c, bc, reac, acc, dt_, damping_, lam,
                        lam_dot)


@ti.kernel
def step_serial(u: ti.types.ndarray(ndim=1), v: ti.types.ndarray(ndim=1), own_ptr: ti.types.ndarray(ndim=1),
                bar_j: ti.types.ndarray(ndim=1), bar_s: ti.types.ndarray(ndim=1), tab: ti.types.ndarray(ndim=1),
                force: ti.types.ndarray(ndim=1), in_ptr: ti.types.ndarray(ndim=1),
                in_bar: ti.types.ndarray(ndim=1), mass: ti.types.ndarray(ndim=1),
                node_c: ti.types.ndarray(ndim=1), bc: ti.types.ndarray(ndim=1), reac: ti.types.ndarray(ndim=1),
                acc: ti.types.ndarray(ndim=1), step0: ti.i32, dt: ti.f64, damping: ti.f64, rate: ti.f64,
                t_ramp: ti.f64, lam0: ti.f64, nsteps: ti.i32):
    """nsteps time steps in one launch on one thread, for small lattices where a launch per step
    costs more than the step itself. Same per-element arithmetic as step_parallel."""
    ti.loop_config(serialize=True)
    for s in range(nsteps):
        t = (step0 + s) * dt  # the same rounding as step_parallel
        for i in range(u.shape[0]):
            own_bar_forces(i, u, own_ptr, bar_j, bar_s, tab, force)
        lam, lam_dot, dt_, damping_ = step_scalars(t, dt, damping, rate, t_ramp, lam0)
        for i in range(u.shape[0]):
            node_update(i, force, own_ptr, in_ptr, in_bar, u, v, mass, node_c, bc, reac, acc, dt_, damping_, lam,
                        lam_dot)


@ti.func
def damage_dissipated(kappa, eps_p, k_r, ea_l):
    """Energy a bar has dissipated once its largest strain was kappa: the work along the envelope
    minus what secant unloading gives back (Kosteski et al. 2024 eq. 14 integrated); ea_l = E A L."""
    out = ti.f64(0.0)
    eps_r = k_r * eps_p
    if kappa >= eps_r:
        out = 0.5 * ea_l * eps_p * eps_r
    elif kappa > eps_p:
        span = eps_r - eps_p
        work = 0.5 * eps_p * eps_p + eps_p * (span * span - (eps_r - kappa) ** 2) / (2.0 * span)
        out = ea_l * (work - 0.5 * eps_p * (eps_r - kappa) / span * kappa)
    return out


@ti.kernel
def energy_partials(u: ti.types.ndarray(ndim=1), v: ti.types.ndarray(ndim=1), own_ptr: ti.types.ndarray(ndim=1),
                    bar_j: ti.types.ndarray(ndim=1), bar_s: ti.types.ndarray(ndim=1),
                    tab: ti.types.ndarray(ndim=1), mass: ti.types.ndarray(ndim=1), acc: ti.types.ndarray(ndim=1),
                    work_part: ti.types.ndarray(ndim=2), out_bar: ti.types.ndarray(ndim=2),
                    out_node: ti.types.ndarray(ndim=2)):
    """Per-block partial sums in a fixed order, in f64. Nodes: E_K, and the work windows are
    flushed into the persistent per-block totals work_part (W_ext, W_damp) and reset. Bars (by
    owner node): E_S and U_D."""
    nn = u.shape[0]
    for blk in range(out_node.shape[0]):
        ek = ti.f64(0.0)
        we = work_part[blk, 0]
        wd = work_part[blk, 1]
        for i in range(blk * ENERGY_BLOCK, ti.min(nn, (blk + 1) * ENERGY_BLOCK)):
            vi = v[i]
            ek += 0.5 * ti.f64(mass[i]) * ti.f64(vi.dot(vi))
            a = acc[i]
            we += ti.f64(a[0])
            wd += ti.f64(a[1])
            acc[i] = ti.zero(a)
        work_part[blk, 0] = we
        work_part[blk, 1] = wd
        out_node[blk, 0] = ek
        out_node[blk, 1] = we
        out_node[blk, 2] = wd
    for blk in range(out_bar.shape[0]):
        es = ti.f64(0.0)
        ud = ti.f64(0.0)
        for i in range(blk * ENERGY_BLOCK, ti.min(nn, (blk + 1) * ENERGY_BLOCK)):
            for b in range(own_ptr[i], own_ptr[i + 1]):
                code = bar_j[b]
                t = tab[code & TYPE_MASK]
                d0 = ti.Vector([ti.f64(t[0]), ti.f64(t[1]), ti.f64(t[2])])
                du = ti.Vector([ti.f64(0.0)] * 3)
                for k in ti.static(range(3)):
                    du[k] = ti.f64(u[code >> TYPE_BITS][k]) - ti.f64(u[i][k])
                L0 = ti.f64(t[3])
                eps, _, _ = bar_strain(du, d0, L0)
                s = bar_s[b]
                kappa = ti.max(ti.f64(s[1]), eps)
                ea = ti.f64(t[4])
                n = bilinear_tension(eps, kappa, ti.f64(s[0]), ti.f64(t[5]), ea)
                es += 0.5 * n * eps * L0
                ud += damage_dissipated(kappa, ti.f64(s[0]), ti.f64(t[5]), ea * L0)
        out_bar[blk, 0] = es
        out_bar[blk, 1] = ud


@ti.kernel
def probe_sums(reac: ti.types.ndarray(ndim=1), nodes: ti.types.ndarray(ndim=1), group: ti.types.ndarray(ndim=1),
               weight: ti.types.ndarray(ndim=1), out: ti.types.ndarray(ndim=1)):
    """out[g] = sum of weight . reaction over the probe nodes of group g, serially (fixed order)."""
    ti.loop_config(serialize=True)
    for g in range(out.shape[0]):
        out[g] = 0.0
    ti.loop_config(serialize=True)
    for k in range(nodes.shape[0]):
        r = reac[nodes[k]]
        w = weight[k]
        out[group[k]] += ti.f64(r[0] * w[0] + r[1] * w[1] + r[2] * w[2])
