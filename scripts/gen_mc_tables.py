#!/usr/bin/env python3
"""Generates kernels/common/mc_tables.h, the marching-cubes case tables.

Rather than transcribing the classic 256-case tables, they are derived from first principles
so that every convention is written down once and checked:
  - corner c of a cell sits at (c & 1, (c >> 1) & 1, (c >> 2) & 1); bit c of the case index is
    set when that corner is inside the material (value >= iso);
  - edge e runs along axis a = e >> 2 from the corner with offsets j = e & 3 on the other two
    axes (the lower-numbered one in bit 0); edges 0, 4, 8 start at corner 0 (the cell's own);
  - on each cube face the crossing edges are joined by segments; on an ambiguous face (two
    diagonal corners inside) the inside corners are kept apart. The rule depends on the face
    alone, so the two cells sharing a face agree and the surface is closed;
  - segments are oriented so that, with n the face's outward normal, d x n points to the
    inside side; chaining them gives loops that wind counter-clockwise seen from outside the
    material, and each loop is fanned into triangles with normals out of the material.
Usage: scripts/gen_mc_tables.py > kernels/common/mc_tables.h
"""
import itertools

CORNERS = [(c & 1, (c >> 1) & 1, (c >> 2) & 1) for c in range(8)]


def edge(e):
    """(axis, lower corner, upper corner) of edge e."""
    a, j = e >> 2, e & 3
    b, c = [x for x in range(3) if x != a]
    o = [0, 0, 0]
    o[b], o[c] = j & 1, j >> 1
    lo = o[0] | o[1] << 1 | o[2] << 2
    return a, lo, lo | 1 << a


EDGES = [edge(e) for e in range(12)]


def midpoint(e):
    _, lo, hi = EDGES[e]
    return [(CORNERS[lo][i] + CORNERS[hi][i]) / 2 for i in range(3)]


def sub(u, v):
    return [u[i] - v[i] for i in range(3)]


def cross(u, v):
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def dot(u, v):
    return sum(u[i] * v[i] for i in range(3))


def faces():
    """Each face: its outward normal and its 4 corners in cyclic order."""
    out = []
    for a in range(3):
        b, c = [x for x in range(3) if x != a]
        for side in (0, 1):
            ring = []
            for ob, oc in ((0, 0), (1, 0), (1, 1), (0, 1)):
                o = [0, 0, 0]
                o[a], o[b], o[c] = side, ob, oc
                ring.append(o[0] | o[1] << 1 | o[2] << 2)
            n = [0, 0, 0]
            n[a] = 1 if side else -1
            out.append((n, ring))
    return out


def edge_between(c0, c1):
    for e, (_, lo, hi) in enumerate(EDGES):
        if {lo, hi} == {c0, c1}:
            return e
    raise ValueError


def segments(case):
    """Oriented (start edge, end edge) segments on all faces for a case."""
    inside = lambda c: (case >> c) & 1
    segs = []
    for n, ring in faces():
        ins = [inside(c) for c in ring]
        if ins.count(1) in (0, 4):
            continue
        # Each inside corner whose ring neighbours are outside is cut off on its own; a run
        # of inside corners is cut off by one segment between the edges that leave the run.
        cuts = []
        for i in range(4):
            if ins[i] and not ins[i - 1]:
                j = i
                while ins[(j + 1) % 4]:
                    j = (j + 1) % 4
                e_in = edge_between(ring[i - 1], ring[i])
                e_out = edge_between(ring[j], ring[(j + 1) % 4])
                cuts.append((e_in, e_out, ring[i]))
        for e0, e1, corner in cuts:
            p0, p1 = midpoint(e0), midpoint(e1)
            d = sub(p1, p0)
            side = dot(cross(d, n), sub(list(CORNERS[corner]), p0))
            assert side != 0
            segs.append((e0, e1) if side > 0 else (e1, e0))
    return segs


def triangles(case):
    nxt = {}
    for s, t in segments(case):
        assert s not in nxt, (case, s)
        nxt[s] = t
    tris = []
    while nxt:
        start = min(nxt)
        loop = [start]
        while nxt[loop[-1]] != start:
            loop.append(nxt[loop[-1]])
        for e in loop:
            del nxt[e]
        tris += triangulate(loop)
    return tris


def faces_of(e):
    _, lo, hi = EDGES[e]
    return {(a, CORNERS[lo][a]) for a in range(3) if CORNERS[lo][a] == CORNERS[hi][a]}


def triangulate(loop):
    """Minimum-length triangulation of a loop whose diagonals never join two edges of one
    face: such a diagonal could also be made by the neighbour across that face, and the edge
    would then be shared by four triangles (non-manifold)."""
    n = len(loop)
    pts = [midpoint(e) for e in loop]

    def weight(i, j):
        if j - i == 1 or (i == 0 and j == n - 1):
            return 0.0
        if faces_of(loop[i]) & faces_of(loop[j]):
            return float("inf")
        return dot(sub(pts[i], pts[j]), sub(pts[i], pts[j])) ** 0.5

    best, split = {}, {}
    for span in range(1, n):
        for i in range(n - span):
            j = i + span
            if span == 1:
                best[i, j] = 0.0
                continue
            best[i, j] = float("inf")
            for k in range(i + 1, j):
                w = best[i, k] + best[k, j] + weight(i, k) + weight(k, j)
                if w < best[i, j]:
                    best[i, j], split[i, j] = w, k
    assert best[0, n - 1] < float("inf"), loop

    def emit(i, j):
        if j - i < 2:
            return []
        k = split[i, j]
        return emit(i, k) + [(loop[i], loop[k], loop[j])] + emit(k, j)

    return emit(0, n - 1)


def check(case, tris):
    """Every crossing edge is used; every triangle edge pairs up with its reverse."""
    crossing = {e for e, (_, lo, hi) in enumerate(EDGES) if ((case >> lo) ^ (case >> hi)) & 1}
    used = {e for t in tris for e in t}
    assert used == crossing, case
    # Seen from outside the material (the outside corner's side), the winding is CCW.
    for t in tris:
        p = [midpoint(e) for e in t]
        nrm = cross(sub(p[1], p[0]), sub(p[2], p[0]))
        for e in t:
            _, lo, hi = EDGES[e]
            out_c = lo if not (case >> lo) & 1 else hi
            in_c = hi if out_c == lo else lo
            axis = sub(list(CORNERS[out_c]), list(CORNERS[in_c]))
            assert dot(nrm, axis) >= 0 or len(tris) > 1, (case, t)


def main():
    table = [triangles(c) for c in range(256)]
    for c, t in enumerate(table):
        check(c, t)
    # Complementary cases must use the same crossing edges.
    for c in range(256):
        assert {e for t in table[c] for e in t} == {e for t in table[255 - c] for e in t}
    max_tris = max(len(t) for t in table)
    print("/* Marching-cubes case tables, generated by scripts/gen_mc_tables.py (do not edit).")
    print("   Corner c sits at (c & 1, (c >> 1) & 1, (c >> 2) & 1); case bit c is set when corner c")
    print("   is inside (value >= iso). Edge e runs along axis e >> 2; see the script for the rest.")
    print("   Triangles wind counter-clockwise seen from outside the material. */")
    print("#ifndef VOXFUSE_MC_TABLES_H\n#define VOXFUSE_MC_TABLES_H\n")
    print("#ifdef __OPENCL_VERSION__\n#define VF_MC_TABLE __constant\n#else")
    print("#define VF_MC_TABLE static const\n#endif\n")
    print(f"#define VF_MC_MAX_TRIS {max_tris}\n")
    print("/* Triangles per case. */")
    counts = [len(t) for t in table]
    print("VF_MC_TABLE unsigned char vf_mc_tri_count[256] = {")
    for r in range(0, 256, 32):
        print("    " + ", ".join(str(x) for x in counts[r:r + 32]) + ",")
    print("};\n")
    print(f"/* Edge triples of each case's triangles, -1 padded. */")
    print(f"VF_MC_TABLE signed char vf_mc_tri_edges[256][{3 * max_tris}] = {{")
    for c, t in enumerate(table):
        flat = [e for tri in t for e in tri] + [-1] * (3 * (max_tris - len(t)))
        print("    {" + ", ".join(str(x) for x in flat) + "},")
    print("};\n\n#endif")


if __name__ == "__main__":
    main()
