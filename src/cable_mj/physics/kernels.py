"""Every JIT kernel of the closed loop, in one file: the physics step and the per-step scoring.

**Why one file.** Numba caches a compiled kernel keyed on the stamp of the file that defines
it, and nothing else: a kernel that inlined a function from another module kept running the
old code after that module changed (an edited tension law in ``twin.py`` went unnoticed by
``rollout.py``'s cached kernel until the cache was deleted). So every cached kernel here calls
only functions defined here; ``tests/test_kernels.py`` checks that no cached kernel in the
package reaches a jitted function of another module, and that an edit to this file takes
effect in a fresh process.

**The physics** (docs/physics.md, the model MuJoCo integrates), per system, with u_i the unit vector
from the object to robot i and ell_i = |r_i - r_B| + p_i::

    T_i          = k max(ell_i - l0, 0)                     (cables pull, never push)
    m  a_B       = sum_i T_i u_i - c v_B                    (Eqn 1 as decoded in docs/physics.md)
    m_r a_p,i    = (F_stall / V_max) V_i - (F_stall / v_free) v_p,i - T_i + F_limit,i

and one step is MuJoCo's ``implicitfast`` step for this model: every velocity-linear force
(back-EMF, table resistance) is implicit, ``v' = v + h f / (m + h b)``, then ``q' = q + h v'``.
The reel travel stop is MuJoCo's soft joint limit written out: for a single constraint on a
diagonal mass matrix MuJoCo's solver returns exactly ``a = d a_ref + (1 - d) a_free`` with
``a_ref = -b_ref v - k_ref d r`` whenever that pushes away from the stop.

**The layout is structure of arrays**: every per-episode quantity is a row of length B (the
batch), robot quantities are (N, B), and the constants of each episode are a column of an
(NC, B) table, so episodes may differ in their physics (domain randomisation). The inner loops
run over episodes, so LLVM turns them into SIMD code (AVX2/AVX-512 lanes are episodes); the
loop indices are unsigned so no negative-index wraparound blocks the vectoriser, and
``error_model="numpy"`` drops the zero-division checks that would. Stopped episodes are
computed but not written (selects, not branches). Episodes are split into chunks that fit in
L1 and the chunks are spread over numba's threads.

**Bit for bit.** Every formula is evaluated in the same order as the scalar code it replaced,
with no fast-math and no fused multiply-add, so each episode's trajectory is the same to the
last bit whatever the batch, chunk or thread count.

**Scoring per physics step j** (t_j = j h), with dist_j the object-target distance after step j
(see :mod:`cable_mj.envs.batch` for what the accumulators mean).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import uint64

# Rows of the per-episode constant table (NC, B).
(
    K,
    L0,
    MASS,
    TABLE_C,
    REEL_M,
    GAIN,
    BEMF,
    P_MIN,
    P_MAX,
    LIM_D,
    LIM_K,
    LIM_B,
    H,
    V_MAX,
    L_BREAK,
    SCALE_OBJ,
    SCALE_REEL,
    EMF_K,
    INV_R,
) = range(19)
N_CONSTANTS = 19

# Rows of the per-episode accumulator (NA, B). Step indices are stored as exact floats; -1 means
# "not yet" (END: still running; ARRIVE: never arrived; SETTLE: outside the radius now).
COST, END, ARRIVE, SETTLE, DIST, ENERGY, SQ_AFTER, MAX_AFTER, IN_AFTER, N_AFTER = range(10)
N_ACCUMULATORS = 10

#: Episodes per chunk: a chunk's state, constants and scratch stay in L1 across its substeps.
CHUNK = 64


# -- the physics law, one system at a time (inlined into the loops below) -----------------------


@numba.njit(inline="always", error_model="numpy")
def _tension(k, l0, ell):
    """Hooke's law on a pull-only cable."""
    return k * (ell - l0) if ell > l0 else 0.0


@numba.njit(inline="always", error_model="numpy")
def _reel_force(gain, bemf, v_max, volts, v, tension):
    """Motor drive (clipped voltage) minus back-EMF minus the cable's pull, at the cable."""
    u = min(max(volts, -v_max), v_max)
    return gain * u - bemf * v - tension


@numba.njit(inline="always", error_model="numpy")
def _limit_acceleration(d, lim_k, lim_b, p_min, p_max, p, v, a_free):
    """Reel acceleration with MuJoCo's soft travel stop applied (see the module docstring)."""
    r = p - p_min
    a_ref = -lim_b * v - lim_k * d * r
    lower = d * a_ref + (1.0 - d) * a_free
    r2 = p_max - p  # upper stop: the constraint coordinate is -p
    a_ref2 = -lim_b * (-v) - lim_k * d * r2
    upper = -(d * a_ref2 + (1.0 - d) * (-a_free))
    out = upper if (r2 < 0.0 and a_ref2 > -a_free) else a_free
    return lower if (r < 0.0 and a_ref > a_free) else out


@numba.njit(inline="always", error_model="numpy")
def _power(emf_k, inv_r, volts, v_max, v):
    """Electrical power V I drawn by a motor whose cable-side speed is v: I = (V - K v) / R."""
    u = min(max(volts, -v_max), v_max)
    return u * (u - emf_k * v) * inv_r


@numba.njit(inline="always", error_model="numpy")
def _score(acc, b, j, dist, longest, broke_at, radius, h, track_from, run):
    """Fold physics step ``j``'s distance into episode ``b``'s accumulator if ``run``; returns
    whether the episode still runs (False once a cable broke). Written as selects, not branches,
    so the loop over episodes vectorises."""
    inside = dist <= radius
    arrive, settle = acc[ARRIVE, b], acc[SETTLE, b]
    acc[ARRIVE, b] = j if (run and inside and arrive < 0) else arrive
    new_settle = (j if settle < 0 else settle) if inside else -1.0
    acc[SETTLE, b] = new_settle if run else settle
    acc[DIST, b] = dist if run else acc[DIST, b]
    acc[COST, b] = acc[COST, b] + dist * h if run else acc[COST, b]
    after = run and j >= track_from
    acc[SQ_AFTER, b] = acc[SQ_AFTER, b] + dist * dist if after else acc[SQ_AFTER, b]
    acc[MAX_AFTER, b] = max(acc[MAX_AFTER, b], dist) if after else acc[MAX_AFTER, b]
    acc[IN_AFTER, b] = acc[IN_AFTER, b] + (1.0 if inside else 0.0) if after else acc[IN_AFTER, b]
    acc[N_AFTER, b] = acc[N_AFTER, b] + 1.0 if after else acc[N_AFTER, b]
    broke = run and longest > broke_at
    acc[END, b] = j if broke else acc[END, b]
    return run and not broke


# -- the batched step ---------------------------------------------------------------------------


@numba.njit(error_model="numpy", cache=True)
def geometry(rx, ry, x, y, dx, dy, reach):
    """dx, dy, reach (N, B) of the cables' outer segments at positions x, y: what the next step's
    forces read (the step keeps them current, so each is computed once per step)."""
    n, batch = rx.shape
    for i in range(n):
        for b in range(uint64(0), uint64(batch)):
            ddx = rx[i, b] - x[b]
            ddy = ry[i, b] - y[b]
            dx[i, b] = ddx
            dy[i, b] = ddy
            reach[i, b] = np.sqrt(ddx * ddx + ddy * ddy)


@numba.njit(error_model="numpy", inline="always")
def _advance_chunk(
    c,
    rx,
    ry,
    tx,
    ty,
    x,
    y,
    vx,
    vy,
    p,
    v,
    dx,
    dy,
    reach,
    volts,
    intact,
    live,
    step0,
    track_from,
    substeps,
    radius,
    acc,
    fx,
    fy,
    longest,
    lo,
    hi,
):
    """``substeps`` physics steps of the live episodes lo..hi-1, scored after each step. Inlined
    into the parallel loop of :func:`advance`, whose arrays numba marks as not aliasing each
    other: called as a function, LLVM would need more runtime overlap checks than it allows."""
    n = rx.shape[0]
    ulo, uhi = uint64(lo), uint64(hi)
    for s in range(substeps):
        for b in range(ulo, uhi):
            fx[b] = -c[TABLE_C, b] * vx[b]
            fy[b] = -c[TABLE_C, b] * vy[b]
        for i in range(n):
            for b in range(ulo, uhi):
                t = _tension(c[K, b], c[L0, b], reach[i, b] + p[i, b]) * intact[i, b]
                fx[b] += t * dx[i, b] / reach[i, b]
                fy[b] += t * dy[i, b] / reach[i, b]
                a_free = _reel_force(c[GAIN, b], c[BEMF, b], c[V_MAX, b], volts[i, b], v[i, b], t) / c[REEL_M, b]
                a = _limit_acceleration(
                    c[LIM_D, b], c[LIM_K, b], c[LIM_B, b], c[P_MIN, b], c[P_MAX, b], p[i, b], v[i, b], a_free
                )
                v_new = v[i, b] + c[SCALE_REEL, b] * a
                p_new = p[i, b] + c[H, b] * v_new
                run = live[b]
                v[i, b] = v_new if run else v[i, b]
                p[i, b] = p_new if run else p[i, b]
                e = acc[ENERGY, b] + _power(c[EMF_K, b], c[INV_R, b], volts[i, b], c[V_MAX, b], v_new) * c[H, b]
                acc[ENERGY, b] = e if run else acc[ENERGY, b]
        for b in range(ulo, uhi):
            run = live[b]
            vx_new = vx[b] + c[SCALE_OBJ, b] * fx[b]
            vy_new = vy[b] + c[SCALE_OBJ, b] * fy[b]
            x_new = x[b] + c[H, b] * vx_new
            y_new = y[b] + c[H, b] * vy_new
            vx[b] = vx_new if run else vx[b]
            vy[b] = vy_new if run else vy[b]
            x[b] = x_new if run else x[b]
            y[b] = y_new if run else y[b]
            longest[b] = 0.0
        for i in range(n):
            for b in range(ulo, uhi):
                ddx = rx[i, b] - x[b]
                ddy = ry[i, b] - y[b]
                r = np.sqrt(ddx * ddx + ddy * ddy)
                dx[i, b] = ddx
                dy[i, b] = ddy
                reach[i, b] = r
                longest[b] = max(longest[b], (r + p[i, b]) * intact[i, b])
        for b in range(ulo, uhi):
            ex = x[b] - tx[b]
            ey = y[b] - ty[b]
            live[b] = _score(
                acc,
                b,
                float(step0[b] + s),
                np.sqrt(ex * ex + ey * ey),
                longest[b],
                c[L_BREAK, b],
                radius,
                c[H, b],
                track_from[b],
                live[b],
            )


@numba.njit(error_model="numpy", cache=True, parallel=True)
def advance(
    c,
    rx,
    ry,
    tx,
    ty,
    x,
    y,
    vx,
    vy,
    p,
    v,
    dx,
    dy,
    reach,
    volts,
    intact,
    live,
    step0,
    track_from,
    substeps,
    radius,
    acc,
    fx,
    fy,
    longest,
):
    """One control period (``substeps`` physics steps at held ``volts``) of every live episode,
    in place; an episode whose cable breaks stops at that step (``live`` goes False). ``intact``
    (N, B) is 1.0 for a cable and 0.0 for one that snapped (a fault: it pulls no more and no
    longer counts for a break); multiplying by 1.0 is exact, so intact cables run bit for bit
    as before."""
    batch = x.shape[0]
    for chunk in numba.prange((batch + CHUNK - 1) // CHUNK):
        _advance_chunk(
            c,
            rx,
            ry,
            tx,
            ty,
            x,
            y,
            vx,
            vy,
            p,
            v,
            dx,
            dy,
            reach,
            volts,
            intact,
            live,
            step0,
            track_from,
            substeps,
            radius,
            acc,
            fx,
            fy,
            longest,
            chunk * CHUNK,
            min(batch, (chunk + 1) * CHUNK),
        )


@numba.njit(error_model="numpy", cache=True)
def accelerations(c, rx, ry, x, y, vx, vy, p, v, volts, obj_acc, reel_acc):
    """Continuous-time accelerations (MuJoCo's ``qacc``): object (2, B), reels (N, B)."""
    n, batch = rx.shape
    for b in range(uint64(0), uint64(batch)):
        fx = -c[TABLE_C, b] * vx[b]
        fy = -c[TABLE_C, b] * vy[b]
        for i in range(n):
            ddx = rx[i, b] - x[b]
            ddy = ry[i, b] - y[b]
            r = np.sqrt(ddx * ddx + ddy * ddy)
            t = _tension(c[K, b], c[L0, b], r + p[i, b])
            fx += t * ddx / r
            fy += t * ddy / r
            a_free = _reel_force(c[GAIN, b], c[BEMF, b], c[V_MAX, b], volts[i, b], v[i, b], t) / c[REEL_M, b]
            reel_acc[i, b] = _limit_acceleration(
                c[LIM_D, b], c[LIM_K, b], c[LIM_B, b], c[P_MIN, b], c[P_MAX, b], p[i, b], v[i, b], a_free
            )
        obj_acc[0, b] = fx / c[MASS, b]
        obj_acc[1, b] = fy / c[MASS, b]


@numba.njit(error_model="numpy", cache=True)
def score_block(c, rx, ry, tx, ty, qpos, qvel, volts, live, step0, track_from, radius, acc):
    """Score a block of states another simulator produced (MuJoCo: ``qpos``/``qvel`` (B, S, 2 + N),
    the state after each of S physics steps, under held ``volts`` (N, B)) with the same per-step
    rule the twin uses."""
    batch, steps, nq = qpos.shape
    n = nq - 2
    dist, longest, energy = np.empty((batch, steps)), np.zeros((batch, steps)), np.zeros((batch, steps))
    for b in range(batch):
        for s in range(steps):
            for i in range(n):
                ddx = rx[i, b] - qpos[b, s, 0]
                ddy = ry[i, b] - qpos[b, s, 1]
                longest[b, s] = max(longest[b, s], np.sqrt(ddx * ddx + ddy * ddy) + qpos[b, s, 2 + i])
                energy[b, s] += _power(c[EMF_K, b], c[INV_R, b], volts[i, b], c[V_MAX, b], qvel[b, s, 2 + i]) * c[H, b]
            ex = qpos[b, s, 0] - tx[b]
            ey = qpos[b, s, 1] - ty[b]
            dist[b, s] = np.sqrt(ex * ex + ey * ey)
    score_steps(c, dist, longest, energy, live, step0, track_from, radius, acc)


@numba.njit(error_model="numpy", cache=True)
def score_steps(c, dist, longest, energy, live, step0, track_from, radius, acc):
    """Fold S consecutive physics steps, numbered from ``step0`` (B,), into the accumulators of the
    live episodes: the object-target distance, the longest cable and the motors' energy after
    each step (B, S). An episode stops at the step its cable breaks (``live`` goes False)."""
    batch, steps = dist.shape
    for b in range(batch):
        if not live[b]:
            continue
        for s in range(steps):
            acc[ENERGY, b] += energy[b, s]
            if not _score(
                acc,
                b,
                float(step0[b] + s),
                dist[b, s],
                longest[b, s],
                c[L_BREAK, b],
                radius,
                c[H, b],
                track_from[b],
                True,
            ):
                live[b] = False
                break


# -- the command a motor gets ------------------------------------------------------------------


@numba.njit(error_model="numpy", cache=True)
def command(
    lo,
    hi,
    volts,
    v_max,
    motor_off,
    delay,
    queue,
    steps,
    live,
    hold,
    window_from,
    applied,
    abs_dv,
    ripple_ref,
    ripple_sum,
    ripple_sq,
):
    """The voltage each running motor of episodes lo..hi-1 gets this period, into ``applied``
    (N, B): the command ``volts`` (B, N) clipped to the motor range, issued ``delay`` periods ago
    (``queue`` holds the last commands by period modulo its length; the home hold voltage before
    the first), 0 V from a motor's ``motor_off`` period (B, N) on (a dead motor). Accumulates the
    effort: |dV| against the previous period, and sums for the ripple from period ``window_from``
    on (of the deviation from the window's first voltage, so that a steady motor's ripple is
    exactly 0, not a cancellation error)."""
    n = volts.shape[1]
    slots = queue.shape[0]
    for b in range(lo, hi):
        if not live[b]:
            continue
        k = steps[b]
        for i in range(n):
            u = min(max(volts[b, i], -v_max[b]), v_max[b])
            if delay[b] > 0:
                queue[k % slots, b, i] = u
                issued = k - delay[b]
                u = queue[issued % slots, b, i] if issued >= 0 else hold[b]
            if motor_off[b, i] <= k:
                u = 0.0
            abs_dv[b] += abs(u - applied[i, b])
            if k == window_from:
                ripple_ref[b, i] = u
            if k >= window_from:
                ripple_sum[b, i] += u - ripple_ref[b, i]
                ripple_sq[b, i] += (u - ripple_ref[b, i]) ** 2
            applied[i, b] = u


@numba.njit(error_model="numpy", cache=True)
def committed(queue, steps, delay, hold, motor_off, out):
    """Into ``out`` (D, B, N): the voltage each motor gets in each of the next D periods from the
    commands already in ``queue`` (as :func:`command` keeps it), the home ``hold`` voltage before
    the first issued command arrives, 0 V from a motor's ``motor_off`` period on."""
    depth, batch, n = out.shape
    slots = queue.shape[0]
    for j in range(depth):
        for b in range(batch):
            issued = steps[b] + j - delay[b]
            for i in range(n):
                u = queue[issued % slots, b, i] if issued >= 0 else hold[b]
                out[j, b, i] = 0.0 if motor_off[b, i] <= steps[b] + j else u


# -- what the robots see -----------------------------------------------------------------------


@numba.vectorize(["float64(float64, float64)"], cache=True)
def atan2(y, x):
    """libm's atan2 as a numpy ufunc: the observed angle, the same bits on every CPU and in every
    loop (the compiled one calls libm too). numpy's own ``arctan2`` picks a SIMD loop by CPU, and
    on one with AVX-512 it differs from libm's in the last bit for ~7 % of arguments."""
    return math.atan2(y, x)


@numba.vectorize(["float64(float64)"], cache=True)
def log(x):
    """libm's log as a numpy ufunc, for what runs every period outside the kernels (the memory's
    motor speed, :mod:`cable_mj.methods.memory`): numpy's own float64 ``log`` picks a SIMD loop by
    CPU, and on one with AVX-512 it differs from libm's in the last bit for ~0.3 % of arguments."""
    return math.log(x)


@numba.vectorize(["float64(float64)"], cache=True)
def log10(x):
    """libm's log10 as a numpy ufunc, for the privileged critic's view of each episode's physics,
    read every period (:func:`cable_mj.methods.ppo.learner.physics_inputs`; numpy's ``log10``
    differs by CPU as its ``log`` does)."""
    return math.log10(x)


@numba.njit(error_model="numpy", cache=True)
def observe(rx, ry, x, y, vx, vy, tx, ty, cx, cy, robot_frame, rho_scale, v_scale, out, cross, dot):
    """Every robot's inputs (docs/protocol.md, :mod:`cable_mj.envs.observations`) into ``out`` (B, N, 4), scaled
    and clipped, except the angle: its arguments go to ``cross`` and ``dot`` (B, N), for
    :func:`atan2` over the whole batch."""
    _observe_rows(
        0, rx.shape[1], rx, ry, x, y, vx, vy, tx, ty, cx, cy, robot_frame, rho_scale, v_scale, out, cross, dot
    )


@numba.njit(error_model="numpy", inline="always")
def _observe_rows(lo, hi, rx, ry, x, y, vx, vy, tx, ty, cx, cy, robot_frame, rho_scale, v_scale, out, cross, dot):
    """:func:`observe` for the episodes lo..hi-1."""
    n = rx.shape[0]
    for b in range(lo, hi):
        for i in range(n):
            ox, oy = x[b] - rx[i, b], y[b] - ry[i, b]
            gx, gy = tx[b] - rx[i, b], ty[b] - ry[i, b]
            rho = np.sqrt(ox * ox + oy * oy) - np.sqrt(gx * gx + gy * gy)
            cross[b, i] = gx * oy - gy * ox
            dot[b, i] = gx * ox + gy * oy
            if robot_frame:
                ix, iy = cx[b] - rx[i, b], cy[b] - ry[i, b]
                norm = np.sqrt(ix * ix + iy * iy)
                ix, iy = ix / norm, iy / norm
                v1 = vx[b] * ix + vy[b] * iy
                v2 = vx[b] * -iy + vy[b] * ix
            else:
                v1, v2 = vx[b], vy[b]
            out[b, i, 0] = min(max(rho / rho_scale, -1.0), 1.0)
            out[b, i, 2] = min(max(v1 / v_scale, -1.0), 1.0)
            out[b, i, 3] = min(max(v2 / v_scale, -1.0), 1.0)


# -- one control period, compiled end to end ---------------------------------------------------


@numba.njit(error_model="numpy", cache=True, parallel=True)
def period(system, state, control, settings, volts, noise_std, noise, inputs, progress, broken, inside):
    """One control period of :meth:`cable_mj.envs.batch.BatchEnv.step` in one call, for a loop
    that stays compiled across periods (:meth:`~cable_mj.envs.batch.BatchEnv.kernel_view` hands
    out its arrays): the command, the physics, the step's bookkeeping, then every robot's inputs
    (B, N, 4) into ``inputs``, through the sensor noise (``noise_std`` (B,) times the standard
    normal draws ``noise`` (B, N, 4); none when ``noise`` is empty); Eqn 3's ``progress``,
    ``broken`` and the share of the period ``inside`` the radius (B,). Chunks of episodes run
    on numba's threads, each a :func:`period_rows`. The same numbers as ``step``, to the bit (both
    take the angle from libm's ``atan2``)."""
    batch, n = inputs.shape[:2]
    scratch = period_scratch(batch, n)
    for chunk in numba.prange((batch + CHUNK - 1) // CHUNK):
        lo, hi = chunk * CHUNK, min(batch, (chunk + 1) * CHUNK)
        period_rows(
            lo, hi, system, state, control, settings, volts, noise_std, noise, inputs, progress, broken, inside, scratch
        )


@numba.njit(error_model="numpy", cache=True)
def period_scratch(batch, n):
    """The work arrays of a period of ``batch`` episodes of ``n`` robots (:func:`period_rows`)."""
    ran, before, inside_before = np.empty(batch, np.bool_), np.empty(batch), np.empty(batch)
    step0, fx, fy, longest = np.empty(batch, np.int64), np.empty(batch), np.empty(batch), np.empty(batch)
    return ran, before, inside_before, step0, fx, fy, longest, np.empty((batch, n)), np.empty((batch, n))


@numba.njit(error_model="numpy", cache=True)
def period_rows(
    lo, hi, system, state, control, settings, volts, noise_std, noise, inputs, progress, broken, inside, scratch
):
    """:func:`period` for the episodes lo..hi-1 alone, its physics on the calling thread: what a
    loop that spreads chunks of episodes over threads runs (:mod:`cable_mj.envs.compiled`), to
    the bit the same per episode."""
    _begin_rows(lo, hi, system, state, control, settings, volts, scratch)
    c, rx, ry, tx, ty, cx, cy, intact, track_from, hold = system
    x, y, vx, vy, p, v, dx, dy, reach = state
    step0, fx, fy, longest = scratch[3], scratch[4], scratch[5], scratch[6]
    live, applied, acc, substeps, radius = control[4], control[5], control[10], settings[2], settings[3]
    _advance_chunk(
        c,
        rx,
        ry,
        tx,
        ty,
        x,
        y,
        vx,
        vy,
        p,
        v,
        dx,
        dy,
        reach,
        applied,
        intact,
        live,
        step0,
        track_from,
        substeps,
        radius,
        acc,
        fx,
        fy,
        longest,
        lo,
        hi,
    )
    _end_rows(lo, hi, system, state, control, settings, noise_std, noise, inputs, progress, broken, inside, scratch)


@numba.njit(error_model="numpy", inline="always")
def _begin_rows(lo, hi, system, state, control, settings, volts, scratch):
    """A period's start for episodes lo..hi-1: the command, and what its end compares against."""
    c, hold = system[0], system[9]
    steps, live, acc, window_from, substeps = control[3], control[4], control[10], settings[0], settings[2]
    ran, before, inside_before, step0 = scratch[0], scratch[1], scratch[2], scratch[3]
    for b in range(lo, hi):
        ran[b] = live[b]
    # control: motor_off, delay, queue, steps, live, then applied and the effort sums, then acc
    command(lo, hi, volts, c[V_MAX], *control[:5], hold, window_from, *control[5:10])
    for b in range(lo, hi):
        before[b], inside_before[b], step0[b] = acc[DIST, b], acc[IN_AFTER, b], steps[b] * substeps + 1


@numba.njit(error_model="numpy", inline="always")
def _end_rows(lo, hi, system, state, control, settings, noise_std, noise, inputs, progress, broken, inside, scratch):
    """A period's end for episodes lo..hi-1: the step's bookkeeping, then the robots' inputs."""
    c, rx, ry, tx, ty, cx, cy, intact, track_from, hold = system
    x, y, vx, vy, p, v, dx, dy, reach = state
    steps, live, acc = control[3], control[4], control[10]
    n_periods, substeps, robot_frame, rho_scale, v_scale, phi_scale = (
        settings[1],
        settings[2],
        settings[4],
        settings[5],
        settings[6],
        settings[7],
    )
    ran, before, inside_before, cross, dot = scratch[0], scratch[1], scratch[2], scratch[7], scratch[8]
    n = rx.shape[0]
    for b in range(lo, hi):
        steps[b] += ran[b]
        progress[b] = before[b] - acc[DIST, b] if ran[b] else 0.0
        broken[b] = ran[b] and not live[b]
        live[b] = live[b] and steps[b] < n_periods
        inside[b] = (acc[IN_AFTER, b] - inside_before[b]) / substeps
    _observe_rows(lo, hi, rx, ry, x, y, vx, vy, tx, ty, cx, cy, robot_frame, rho_scale, v_scale, inputs, cross, dot)
    for b in range(lo, hi):
        for i in range(n):
            phi = np.arctan2(cross[b, i], dot[b, i])
            phi = np.pi if phi <= -np.pi else phi
            inputs[b, i, 1] = min(max(phi / phi_scale, -1.0), 1.0)
            for j in range(4 if len(noise) else 0):  # observations.add_sensor_noise
                inputs[b, i, j] = min(max(inputs[b, i, j] + noise[b, i, j] * noise_std[b], -1.0), 1.0)


# -- the oracle's model: the twin run ahead in a planner's head ---------------------------------
# Plain loops around :func:`advance`: its compiled parallel steps are reused as they are (threads
# and all), so these kernels compile in seconds, not the ~20 s that inlining its body costs.


@numba.njit(error_model="numpy")
def _ahead_scratch(n, batch):
    """Scratch for :func:`_run_ahead` on a batch: geometry (N, B) x 3, then accumulators, a zero
    row (no target, step 0), forces, longest cable and the live rows."""
    geo = (np.empty((n, batch)), np.empty((n, batch)), np.empty((n, batch)))
    rest = (np.zeros((N_ACCUMULATORS, batch)), np.zeros(batch), np.zeros(batch, dtype=np.int64))
    return geo, rest, (np.empty(batch), np.empty(batch), np.empty(batch)), np.empty(batch, dtype=np.bool_)


@numba.njit(error_model="numpy")
def _run_ahead(c, rx, ry, intact, x, y, vx, vy, p, v, geo, rest, forces, live, volts, substeps):
    """One control period at ``volts`` of the live rows of a state a planner runs ahead:
    :func:`advance` with no target and nothing of its scoring kept but the break."""
    (dx, dy, reach), (acc, origin, steps), (fx, fy, longest) = geo, rest, forces
    advance(
        c,
        rx,
        ry,
        origin,
        origin,
        x,
        y,
        vx,
        vy,
        p,
        v,
        dx,
        dy,
        reach,
        volts,
        intact,
        live,
        steps,
        steps,
        substeps,
        0.0,
        acc,
        fx,
        fy,
        longest,
    )


@numba.njit(error_model="numpy", cache=True)
def predict(c, rx, ry, intact, x, y, vx, vy, p, v, volts, periods, substeps):
    """Run the state x, y, vx, vy (B,), p, v (N, B) ahead in place, each row under its own
    physics: row b for ``periods[b]`` control periods, period j at ``volts[j]`` (D, N, B). The
    steps of :func:`advance` (a row whose cable breaks stops for the rest of that period), in
    one call instead of one per period."""
    n, batch = p.shape
    geo, rest, forces, live = _ahead_scratch(n, batch)
    geometry(rx, ry, x, y, geo[0], geo[1], geo[2])
    for j in range(periods.max()):
        for b in range(batch):
            live[b] = periods[b] > j
        _run_ahead(c, rx, ry, intact, x, y, vx, vy, p, v, geo, rest, forces, live, volts[j], substeps)


@numba.njit(error_model="numpy", cache=True)
def reel_law(c, rx, ry, intact, x, y, vx, vy, p, v, goal, period, corrections, substeps, volts):
    """The oracle's command (:mod:`cable_mj.methods.oracle.planner`) into ``volts`` (N, B): from
    the state x, y, vx, vy (B,), p, v (N, B) its command takes effect in, the voltage that holds
    each cable's tension and moves its reel to ``goal`` (N, B) in one ``period`` (a motor as a stiff
    velocity source), then ``corrections`` times: one period simulated at that voltage, corrected
    by the reel's miss. Clipped to the motor range. The state is not changed."""
    n, batch = p.shape
    sx, sy, svx, svy = np.empty(batch), np.empty(batch), np.empty(batch), np.empty(batch)
    sp, sv, clipped = np.empty((n, batch)), np.empty((n, batch)), np.empty((n, batch))
    geo, rest, forces, live = _ahead_scratch(n, batch)
    dx, dy, reach = geo
    geometry(rx, ry, x, y, dx, dy, reach)
    for i in range(n):
        for b in range(batch):
            tension = c[K, b] * max(reach[i, b] + p[i, b] - c[L0, b], 0.0)
            volts[i, b] = (tension + c[BEMF, b] * (goal[i, b] - p[i, b]) / period) / c[GAIN, b]
    for k in range(corrections):
        if k > 0:  # the simulated period moved the geometry on
            geometry(rx, ry, x, y, dx, dy, reach)
        sx[:], sy[:], svx[:], svy[:], sp[:], sv[:], live[:] = x, y, vx, vy, p, v, True
        for i in range(n):
            for b in range(batch):
                clipped[i, b] = min(max(volts[i, b], -c[V_MAX, b]), c[V_MAX, b])
        _run_ahead(c, rx, ry, intact, sx, sy, svx, svy, sp, sv, geo, rest, forces, live, clipped, substeps)
        for i in range(n):
            for b in range(batch):
                volts[i, b] = volts[i, b] + c[BEMF, b] / c[GAIN, b] * (goal[i, b] - sp[i, b]) / period
    for i in range(n):
        for b in range(batch):
            volts[i, b] = min(max(volts[i, b], -c[V_MAX, b]), c[V_MAX, b])


@numba.njit(error_model="numpy", cache=True)
def plan_point(times, reels, start, t, out):
    """Into ``out`` (B, N): each row's planned reel lengths at time ``t`` (B,) of its plan, which
    starts at ``start`` (B,): times (B, M + 1) and reels (B, M + 1, N) at the plan's points, linear
    between them, held before the start and after the end."""
    batch, points = times.shape
    last = points - 1
    for b in range(batch):
        local = min(max(t[b] - start[b], 0.0), times[b, last])
        reached = 0
        for k in range(points):
            reached += 1 if times[b, k] <= local else 0
        j = min(max(reached - 1, 0), last - 1)
        t0, t1 = times[b, j], times[b, j + 1]
        f = (local - t0) / (t1 - t0) if t1 > t0 else 1.0
        for i in range(reels.shape[2]):
            out[b, i] = reels[b, j, i] * (1.0 - f) + reels[b, j + 1, i] * f
