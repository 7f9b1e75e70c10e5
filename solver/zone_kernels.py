"""Fence-zone constraints for the kernels (numba): signed distances, their derivatives, the PHR terms.

A zone z is packed into three arrays (see :func:`solver.zones.pack_zones`):

* ``params`` (Z, 6): kind (0 polygon, 1 circle), side s (+1 inclusion, -1 exclusion), margin m (metres),
  circle centre (x, y) and radius (metres; unused for polygons);
* ``offsets`` (Z+1,) int64: zone z's polygon vertices are ``vertices[offsets[z]:offsets[z+1]]``;
* ``vertices`` (V, 2): every polygon's vertices, counter-clockwise, metres.

The constraint at a position p is g_z(p) = s * d_z(p) + m <= 0, with d_z the signed distance to the zone's
boundary (positive outside the zone, negative inside): inside an inclusion zone by at least m, outside an
exclusion zone by at least m. The polygon distance is the exact point-to-edge distance with the sign from
the crossing number. Its gradient is the unit vector from the nearest boundary point (the outward edge
normal on the boundary itself); its Hessian is zero where the nearest point is inside an edge and
(I - u u^T) / d where it is a vertex. On the measure-zero set of points equidistant from two features the
nearest one found first is used (a one-sided derivative; the kernels see a piecewise smooth function).

Inequalities enter the augmented Lagrangian in PHR form, per node k >= 1 and zone z:
    P(g, lambda, mu) = (max(0, lambda + mu g)^2 - lambda^2) / (2 mu)
(= mu/2 max(0, g + lambda/mu)^2 up to a constant), with gradient max(0, lambda + mu g) grad g and Hessian
mu grad g grad g^T + max(0, lambda + mu g) hess g where lambda + mu g > 0, and the update
lambda <- max(0, lambda + mu g).

g is 1-Lipschitz in p (|grad d| = 1), so g(p) <= g(p_ref) + |p - p_ref|: where a node has moved too little
since its last exact evaluation to make its term active, the evaluation is skipped (its term and derivatives
are exactly zero). Most nodes of a plan lie far from every fence, so an iteration costs O(K) plus the
exact evaluations near fences.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from solver.model import NUMBA_OPTIONS

POLYGON = 0
CIRCLE = 1
# Below this distance (m) from the boundary the gradient is the edge normal (circle: +x) and the Hessian 0.
BOUNDARY_EPS = 1e-9


@njit(**NUMBA_OPTIONS)
def polygon_signed_distance(vertices: np.ndarray, lo: int, hi: int, px: float, py: float):
    """Signed distance (m, negative inside) from (px, py) to the CCW polygon ``vertices[lo:hi]`` and its
    derivatives: returns (d, dx, dy, dxx, dxy, dyy)."""
    best = np.inf
    qx = 0.0
    qy = 0.0
    at_vertex = False
    nx = 1.0
    ny = 0.0
    inside = False
    for i in range(lo, hi):
        j = i + 1 if i + 1 < hi else lo
        ax = vertices[i, 0]
        ay = vertices[i, 1]
        ex = vertices[j, 0] - ax
        ey = vertices[j, 1] - ay
        length2 = ex * ex + ey * ey
        t = ((px - ax) * ex + (py - ay) * ey) / length2
        clamped = False
        if t <= 0.0:
            t = 0.0
            clamped = True
        elif t >= 1.0:
            t = 1.0
            clamped = True
        cx = ax + t * ex
        cy = ay + t * ey
        d2 = (px - cx) * (px - cx) + (py - cy) * (py - cy)
        if d2 < best:
            best = d2
            qx = cx
            qy = cy
            at_vertex = clamped
            inv = 1.0 / math.sqrt(length2)
            nx = ey * inv
            ny = -ex * inv
        if (ay > py) != (vertices[j, 1] > py):
            if px < ax + ex * (py - ay) / ey:
                inside = not inside
    d = math.sqrt(best)
    sign = -1.0 if inside else 1.0
    if d <= BOUNDARY_EPS:
        return sign * d, nx, ny, 0.0, 0.0, 0.0
    ux = (px - qx) / d
    uy = (py - qy) / d
    if at_vertex:
        c = sign / d
        return sign * d, sign * ux, sign * uy, c * (1.0 - ux * ux), -c * ux * uy, c * (1.0 - uy * uy)
    return sign * d, sign * ux, sign * uy, 0.0, 0.0, 0.0


@njit(**NUMBA_OPTIONS)
def circle_signed_distance(cx: float, cy: float, radius: float, px: float, py: float):
    """Signed distance (m, negative inside) from (px, py) to the circle and its derivatives:
    (d, dx, dy, dxx, dxy, dyy)."""
    rx = px - cx
    ry = py - cy
    r = math.hypot(rx, ry)
    if r <= BOUNDARY_EPS:
        return r - radius, 1.0, 0.0, 0.0, 0.0, 0.0
    ux = rx / r
    uy = ry / r
    c = 1.0 / r
    return r - radius, ux, uy, c * (1.0 - ux * ux), -c * ux * uy, c * (1.0 - uy * uy)


@njit(**NUMBA_OPTIONS)
def zone_constraint(params: np.ndarray, offsets: np.ndarray, vertices: np.ndarray, z: int, px: float, py: float):
    """g_z(p) = s d_z(p) + m and its derivatives at (px, py): (g, gx, gy, gxx, gxy, gyy), metres."""
    if int(params[z, 0]) == CIRCLE:
        d, dx, dy, dxx, dxy, dyy = circle_signed_distance(params[z, 3], params[z, 4], params[z, 5], px, py)
    else:
        d, dx, dy, dxx, dxy, dyy = polygon_signed_distance(vertices, offsets[z], offsets[z + 1], px, py)
    s = params[z, 1]
    return s * d + params[z, 2], s * dx, s * dy, s * dxx, s * dxy, s * dyy


@njit(**NUMBA_OPTIONS)
def evaluate_zones(
    states: np.ndarray,
    params: np.ndarray,
    offsets: np.ndarray,
    vertices: np.ndarray,
    lam: np.ndarray,
    mu: float,
    ref: np.ndarray,
    g_out: np.ndarray,
) -> tuple[float, float]:
    """The zones' PHR sum and the largest violation max(0, g) (m) over nodes 1..K of ``states`` (K+1, 3).

    ``lam`` (K+1, Z) are the multipliers, ``mu`` the penalty. ``g_out`` (K+1, Z) receives g at each node
    and zone, or, where the term is provably inactive, an upper bound on it that is <= -lambda/mu.
    ``ref`` (K+1, Z, 3) holds (x, y, g) of each node-zone's last exact evaluation (g = inf: none yet) and is
    updated where an exact evaluation is made.
    """
    num_zones = params.shape[0]
    total = 0.0
    worst = 0.0
    for node in range(1, states.shape[0]):
        px = states[node, 0]
        py = states[node, 1]
        for z in range(num_zones):
            moved = math.hypot(px - ref[node, z, 0], py - ref[node, z, 1])
            bound = ref[node, z, 2] + moved
            lz = lam[node, z]
            if lz + mu * bound <= 0.0:
                g_out[node, z] = bound
                total -= lz * lz / (2.0 * mu)
                continue
            g = zone_constraint(params, offsets, vertices, z, px, py)[0]
            ref[node, z, 0] = px
            ref[node, z, 1] = py
            ref[node, z, 2] = g
            g_out[node, z] = g
            if g > worst:
                worst = g
            shifted = lz + mu * g
            if shifted > 0.0:
                total += (shifted * shifted - lz * lz) / (2.0 * mu)
            else:
                total -= lz * lz / (2.0 * mu)
    return total, worst


@njit(**NUMBA_OPTIONS)
def zone_violation(states: np.ndarray, params: np.ndarray, offsets: np.ndarray, vertices: np.ndarray) -> float:
    """max over nodes 1..K and zones of max(0, g_z(p_k)), metres (0 without zones)."""
    worst = 0.0
    for node in range(1, states.shape[0]):
        for z in range(params.shape[0]):
            g = zone_constraint(params, offsets, vertices, z, states[node, 0], states[node, 1])[0]
            if g > worst:
                worst = g
    return worst


@njit(**NUMBA_OPTIONS)
def update_zone_multipliers(lam: np.ndarray, mu: float, g: np.ndarray) -> None:
    """lambda <- max(0, lambda + mu g) for every node 1..K and zone, in place (``g`` as left by
    :func:`evaluate_zones`: where it is a bound, the update gives 0 as the exact value would)."""
    for node in range(1, lam.shape[0]):
        for z in range(lam.shape[1]):
            lam[node, z] = max(0.0, lam[node, z] + mu * g[node, z])
