"""The per-query Sibson weights as one compiled kernel (``srl_common.compiled.kernel``).

The method is ``natural_neighbour``'s (its module docstring): the hull test, the nearest-hull-
point fallback pulled in by the margin, the site test, the Bowyer-Watson cavity (tetrahedra whose
circumsphere holds x), the nudge off a cavity face's plane, and for each cavity face (a, b, c)
its new Voronoi vertex g = x + (|q_a|^2 q_b x q_c + |q_b|^2 q_c x q_a + |q_c|^2 q_a x q_b) /
(2 q_a . (q_b x q_c)), q_v = v - x; vertex j of tetrahedron T takes the signed volume det(s (g_k -
c_T), s (g_l - c_T), s (g_m - c_T)) over its three faces (k, l, m the other vertices, cofactor
order), and the weights are the normalised, clipped sums. Written as scalar loops over the few
cavity tetrahedra, so a query costs a few microseconds instead of numpy's ~25 calls on tiny
arrays.

The arithmetic is the numpy path's term for term except where numpy's kernels sum in their own
order (the dot products of BLAS and einsum, the matmul of the numerator table) and the 3x3
determinant: numpy takes it from an LU factorisation (exp of the log-determinant), the kernel
from the cofactor expansion r0 . (r1 x r2). Both are backward stable, so the weights agree to
rounding relative to the volumes summed (``test_ikns_sibson_kernel``: within 1e-9 of the numpy
path kept there as a reference, and against an independent Voronoi-volume computation).

The query-independent tables are packed into a few float64 / int64 arrays (``pack``) so a call
passes few arguments (numba's dispatch costs per argument).
"""

from __future__ import annotations

import math

import numpy as np

from srl_common.compiled import kernel

#: Columns of the per-tetrahedron table: corners (12), circumcentre (3), squared circumradius,
#: orientation, the four faces' plane limits.
TET_CENTRE, TET_RADIUS2, TET_ORIENTATION, TET_PLANE_LIMIT, TET_COLUMNS = 12, 15, 16, 17, 21
#: Columns of the per-hull-triangle table: corner a (3), edges b - a, c - a (6), inverse Gram
#: matrix (4), corners a, b, c (9), boundary edges b - a, c - b, a - c (9), their squared lengths (3).
FACET_A, FACET_EDGES, FACET_GRAM, FACET_CORNERS, FACET_BOUNDARY, FACET_LENGTHS2, FACET_COLUMNS = (
    0, 3, 9, 13, 22, 31, 34)
#: Entries of the settings vector.
SET_SCALE, SET_INSIDE, SET_MARGIN, SET_SITE2, SET_NUDGE, SET_MEAN, SET_COUNT = 0, 1, 2, 3, 4, 5, 8

#: Kernel status: weights written; no cavity (x on the hull up to rounding: the caller picks the
#: containing simplex and calls again with it forced).
OK, NO_CAVITY = 0, 1

# The faces (a, b, c) opposite vertex i, and the rows (other vertices) of vertex j's cofactor.
_OTHERS = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
_COFACTOR = ((2, 1, 3), (0, 2, 3), (1, 0, 3), (0, 1, 2))


def pack(tetrahedra_float: list[np.ndarray], facets: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The per-tetrahedron and per-facet columns, concatenated into C-contiguous float64 tables."""
    tets = np.ascontiguousarray(np.column_stack([np.asarray(c, dtype=float).reshape(len(c), -1)
                                                 for c in tetrahedra_float]))
    table = np.ascontiguousarray(np.column_stack([np.asarray(c, dtype=float).reshape(len(c), -1)
                                                  for c in facets]))
    return tets, table


@kernel
def _face_terms(x, tets, t, q, pairs, denominator):
    """q_v = v - x (4, 3), the six q_a x q_b (6, 3) in pair order (0,1) (0,2) (0,3) (1,2) (1,3)
    (2,3), and each face's 2 q_a . (q_b x q_c) (4,)."""
    for v in range(4):
        for k in range(3):
            q[v, k] = tets[t, 3 * v + k] - x[k]
    p = 0
    for a in range(4):
        for b in range(a + 1, 4):
            pairs[p, 0] = q[a, 1] * q[b, 2] - q[a, 2] * q[b, 1]
            pairs[p, 1] = q[a, 2] * q[b, 0] - q[a, 0] * q[b, 2]
            pairs[p, 2] = q[a, 0] * q[b, 1] - q[a, 1] * q[b, 0]
            p += 1
    for i in range(4):
        a, b, c = _OTHERS[i]
        bc = _pair(b, c)
        denominator[i] = 2.0 * (q[a, 0] * pairs[bc, 0] + q[a, 1] * pairs[bc, 1] + q[a, 2] * pairs[bc, 2])


@kernel
def _pair(a, b):
    """Index of the pair (a, b), a < b, among the six."""
    if a == 0:
        return b - 1
    if a == 1:
        return b + 1
    return 5


@kernel
def _det3(u, v, w):
    """det of the rows u, v, w: u . (v x w) (cofactor expansion along u)."""
    return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]))


@kernel
def _nearest_hull_point(x, facets, out):
    """The point of the hull's surface nearest to x (closest over its triangles: the plane
    projection inside a triangle, else the nearest point of its edges; first minimum kept).
    Scalars only: no allocation per triangle."""
    best = np.inf
    x0, x1, x2 = x[0], x[1], x[2]
    for f in range(facets.shape[0]):
        row = facets[f]
        # x - a, the first corner's row of x - corners.
        d0, d1, d2 = x0 - row[FACET_CORNERS], x1 - row[FACET_CORNERS + 1], x2 - row[FACET_CORNERS + 2]
        rhs0 = 0.0
        rhs0 += row[FACET_EDGES] * d0
        rhs0 += row[FACET_EDGES + 1] * d1
        rhs0 += row[FACET_EDGES + 2] * d2
        rhs1 = 0.0
        rhs1 += row[FACET_EDGES + 3] * d0
        rhs1 += row[FACET_EDGES + 4] * d1
        rhs1 += row[FACET_EDGES + 5] * d2
        u = row[FACET_GRAM] * rhs0 + row[FACET_GRAM + 1] * rhs1
        v = row[FACET_GRAM + 2] * rhs0 + row[FACET_GRAM + 3] * rhs1
        if u >= 0 and v >= 0 and u + v <= 1:
            p0 = row[FACET_A] + u * row[FACET_EDGES] + v * row[FACET_EDGES + 3]
            p1 = row[FACET_A + 1] + u * row[FACET_EDGES + 1] + v * row[FACET_EDGES + 4]
            p2 = row[FACET_A + 2] + u * row[FACET_EDGES + 2] + v * row[FACET_EDGES + 5]
            d2_plane = (p0 - x0) ** 2 + (p1 - x1) ** 2 + (p2 - x2) ** 2
            if d2_plane < best:
                best = d2_plane
                out[0], out[1], out[2] = p0, p1, p2
        for edge in range(3):
            c = FACET_CORNERS + 3 * edge
            e = FACET_BOUNDARY + 3 * edge
            t0, t1, t2 = x0 - row[c], x1 - row[c + 1], x2 - row[c + 2]
            along = 0.0
            along += t0 * row[e]
            along += t1 * row[e + 1]
            along += t2 * row[e + 2]
            t = min(max(along / row[FACET_LENGTHS2 + edge], 0.0), 1.0)
            p0, p1, p2 = row[c] + t * row[e], row[c + 1] + t * row[e + 1], row[c + 2] + t * row[e + 2]
            d2_edge = (p0 - x0) ** 2 + (p1 - x1) ** 2 + (p2 - x2) ** 2
            if d2_edge < best:
                best = d2_edge
                out[0], out[1], out[2] = p0, p1, p2


@kernel
def sibson_weights(point, sites, tets, vertices, hull, facets, settings, forced, weights, used):
    """Sibson weights of ``point`` (3,) into ``weights`` (N,), the query used (after the fallback
    and the nudge) into ``used`` (3,); returns (status, inside, hull distance).

    ``forced`` >= 0 takes that tetrahedron as the cavity (the caller's containing simplex after
    ``NO_CAVITY``), with the query the fallback gives ``point``.
    """
    sites_count = sites.shape[0]
    scale = settings[SET_SCALE]
    x = np.empty(3)
    x[:] = point
    # Hull test: the largest plane height (planes' outward normals) within the tolerance.
    peak = -np.inf
    for f in range(hull.shape[0]):
        height = hull[f, 0] * x[0] + hull[f, 1] * x[1] + hull[f, 2] * x[2] + hull[f, 3]
        if height > peak or height != height:
            peak = height
    inside = peak <= settings[SET_INSIDE]
    distance = 0.0
    if not inside:
        boundary = np.empty(3)
        _nearest_hull_point(x, facets, boundary)
        gap2 = 0.0
        for k in range(3):
            gap2 += (boundary[k] - x[k]) ** 2
        distance = math.sqrt(gap2)
        for k in range(3):
            x[k] = boundary[k] + settings[SET_MARGIN] * (settings[SET_MEAN + k] - boundary[k])
    used[:] = x
    weights[:] = 0.0
    # At a site: its indicator.
    nearest, nearest2 = 0, np.inf
    for s in range(sites_count):
        d2 = (sites[s, 0] - x[0]) ** 2 + (sites[s, 1] - x[1]) ** 2 + (sites[s, 2] - x[2]) ** 2
        if d2 < nearest2:
            nearest, nearest2 = s, d2
    if nearest2 <= settings[SET_SITE2]:
        weights[nearest] = 1.0
        return OK, inside, distance
    # The cavity: tetrahedra whose circumsphere holds x.
    count = tets.shape[0]
    cavity = np.empty(count, dtype=np.int64)
    size = 0
    if forced >= 0:
        cavity[0] = forced
        size = 1
    else:
        for t in range(count):
            d2 = ((tets[t, TET_CENTRE] - x[0]) ** 2 + (tets[t, TET_CENTRE + 1] - x[1]) ** 2
                  + (tets[t, TET_CENTRE + 2] - x[2]) ** 2)
            if d2 < tets[t, TET_RADIUS2]:
                cavity[size] = t
                size += 1
        if size == 0:
            return NO_CAVITY, inside, distance
    q = np.empty((size, 4, 3))
    pairs = np.empty((size, 6, 3))
    denominator = np.empty((size, 4))
    near_plane = False
    for c in range(size):
        _face_terms(x, tets, cavity[c], q[c], pairs[c], denominator[c])
        for i in range(4):
            if abs(denominator[c, i]) <= tets[cavity[c], TET_PLANE_LIMIT + i]:
                near_plane = True
    if near_plane:
        # x on a cavity face's plane (g at infinity): moved by NUDGE of the scale towards the
        # mean of the cavity's corners (the interpolant is continuous).
        centre = np.zeros(3)
        for c in range(size):
            for v in range(4):
                for k in range(3):
                    centre[k] += sites[vertices[cavity[c], v], k]
        direction = np.empty(3)
        norm2 = 0.0
        for k in range(3):
            direction[k] = centre[k] / (4 * size) - x[k]
            norm2 += direction[k] ** 2
        norm = math.sqrt(norm2)
        for k in range(3):
            unit = (direction[k] / norm) if norm > 0 else (1.0 if k == 0 else 0.0)
            x[k] = x[k] + settings[SET_NUDGE] * scale * unit
        used[:] = x
        for c in range(size):
            _face_terms(x, tets, cavity[c], q[c], pairs[c], denominator[c])
    relative = np.empty((4, 3))
    squared = np.empty(4)
    for c in range(size):
        t = cavity[c]
        s = tets[t, TET_ORIENTATION]
        for v in range(4):
            squared[v] = q[c, v, 0] ** 2 + q[c, v, 1] ** 2 + q[c, v, 2] ** 2
        for i in range(4):
            a, b, cc = _OTHERS[i]
            bc, ac, ab = _pair(b, cc), _pair(a, cc), _pair(a, b)
            for k in range(3):
                numerator = (squared[a] * pairs[c, bc, k] - squared[b] * pairs[c, ac, k]
                             + squared[cc] * pairs[c, ab, k])
                relative[i, k] = s * ((x[k] + numerator / denominator[c, i]) - tets[t, TET_CENTRE + k])
        for j in range(4):
            r0, r1, r2 = _COFACTOR[j]
            weights[vertices[t, j]] += _det3(relative[r0], relative[r1], relative[r2])
    # Exact volumes are >= 0; clipping only removes rounding residue of order 1e-15.
    total = 0.0
    for s in range(sites_count):
        total += weights[s]
    clipped = 0.0
    for s in range(sites_count):
        weights[s] = max(weights[s] / total, 0.0)
        clipped += weights[s]
    for s in range(sites_count):
        weights[s] = weights[s] / clipped
    return OK, inside, distance
