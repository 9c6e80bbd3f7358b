/* Flying-edges marching cubes, one x-row at a time, shared by the kernels
   (kernels/flying_edges.cl) and the scalar reference (host/surfaces/flying_edges_reference.cpp).

   Grids and cells as in mc_shared.h (the volume padded by one `outside` sample on every
   side). Pass 1 packs each padded sample row (Y, Z) into words of inside bits (bit X & 31 of
   word X >> 5: padded sample X >= iso), p->row_words words per row. A cell row (Y, Z) reads
   the four sample rows a = (Y, Z), b = (Y + 1, Z), c = (Y, Z + 1), d = (Y + 1, Z + 1); the
   crossings of its owned edges and its non-trivial cells are bitwise operations on them.
   Pass 2 counts a cell row's vertices (x-, y-, z-edges) and triangles; a prefix sum over
   rows (mc_scan.cl) gives each row its first vertex of each axis and its first triangle;
   pass 3 writes the row's vertices (its x-edge crossings in x order, then y, then z) and its
   triangles (cells in x order, table order within a cell), finding the vertex of each
   edge from the row bases and popcounts of the crossing bits before it. The padding makes
   every row start and end outside, so no trimming is needed beyond skipping empty words. */
#ifndef VOXFUSE_FLYING_EDGES_H
#define VOXFUSE_FLYING_EDGES_H

#include "mc_shared.h"

#ifdef __OPENCL_VERSION__
#define vf_popcount(v) popcount(v)
#define vf_ctz(v) (31 - (vf_int)clz((v) & (0u - (v))))
#else
#define vf_popcount(v) ((vf_uint)__builtin_popcount(v))
#define vf_ctz(v) ((vf_int)__builtin_ctz(v))
#endif

/* Bit i of v, as 0 or 1. */
#define VF_FE_BIT(v, i) (((v) >> (i)) & 1u)

/* Pass 1: the inside bits of padded sample row (Y, Z), p->row_words words to out. Returns 1
   when the row holds a non-finite value (NaN or inf: exponent all ones), else 0. */
VF_FN vf_int vf_fe_row_bits(const VF_GLOBAL float* vol, const McParams* p, vf_int Y, vf_int Z,
                            VF_GLOBAL vf_uint* out) {
  const vf_int nx = p->dims[0], y = Y - 1, z = Z - 1, W = p->row_words;
  const float iso = p->iso;
  if (y < 0 || z < 0 || y >= p->dims[1] || z >= p->dims[2]) {
    for (vf_int w = 0; w < W; ++w) out[w] = 0u;
    return 0;
  }
  const VF_GLOBAL float* row = vol + (long)nx * (y + (long)p->dims[1] * z);
  vf_int bad = 0;
  for (vf_int w = 0; w < W; ++w) {
    const vf_int x0 = 32 * w - 1; /* volume x of bit 0 */
    /* The bits of this word inside the volume (bit 0 of word 0 and the tail are padding). */
    const vf_int lo = x0 < 0 ? -x0 : 0, hi = nx - x0 < 32 ? nx - x0 : 32;
    vf_uint bits = 0u;
    for (vf_int i = lo; i < hi; ++i) {
      const float v = row[x0 + i];
      bits |= (v >= iso ? 1u : 0u) << i;
      bad |= (vf_as_int(v) & 0x7f800000) == 0x7f800000;
    }
    out[w] = bits;
  }
  return bad;
}

/* Word w of a cell row's four sample rows (a, b, c, d) and of the same rows one sample on
   (a1.. : bit i = sample X + 1), with the crossing masks of the edges the row's cells touch:
   x-edges of the four rows, y-edges of cell rows (Y, Z) and (Y, Z + 1), z-edges of cell rows
   (Y, Z) and (Y + 1, Z), and the cells that are neither empty nor full. */
typedef struct {
  vf_uint a, b, c, d, a1, b1, c1, d1;
  vf_uint xa, xb, xc, xd, ya, yc, za, zb, active;
} FeWord;

/* First word of each of the four sample rows of cell row (Y, Z). */
VF_FN void vf_fe_row_starts(const McParams* p, vf_int Y, vf_int Z, vf_uint* s) {
  const vf_uint W = (vf_uint)p->row_words, sy = (vf_uint)p->cells[1] + 1u;
  s[0] = ((vf_uint)Y + sy * (vf_uint)Z) * W;
  s[1] = s[0] + W;
  s[2] = s[0] + sy * W;
  s[3] = s[2] + W;
}

/* 1 when word w of all four rows and the first sample after it are outside: no cell of the
   word touches the surface (most words: the rows beside and beyond the material). */
VF_FN vf_int vf_fe_word_empty(const VF_GLOBAL vf_uint* bits, const vf_uint* s, vf_int W, vf_int w) {
  vf_uint any = bits[s[0] + w] | bits[s[1] + w] | bits[s[2] + w] | bits[s[3] + w];
  if (w + 1 < W)
    any |= (bits[s[0] + w + 1] | bits[s[1] + w + 1] | bits[s[2] + w + 1] | bits[s[3] + w + 1]) & 1u;
  return any == 0u;
}

VF_FN FeWord vf_fe_word(const VF_GLOBAL vf_uint* bits, const vf_uint* s, vf_int W, vf_int w) {
  FeWord f;
  f.a = bits[s[0] + w];
  f.b = bits[s[1] + w];
  f.c = bits[s[2] + w];
  f.d = bits[s[3] + w];
  const int more = w + 1 < W;
  f.a1 = f.a >> 1 | (more ? bits[s[0] + w + 1] << 31 : 0u);
  f.b1 = f.b >> 1 | (more ? bits[s[1] + w + 1] << 31 : 0u);
  f.c1 = f.c >> 1 | (more ? bits[s[2] + w + 1] << 31 : 0u);
  f.d1 = f.d >> 1 | (more ? bits[s[3] + w + 1] << 31 : 0u);
  f.xa = f.a ^ f.a1;
  f.xb = f.b ^ f.b1;
  f.xc = f.c ^ f.c1;
  f.xd = f.d ^ f.d1;
  f.ya = f.a ^ f.b;
  f.yc = f.c ^ f.d;
  f.za = f.a ^ f.c;
  f.zb = f.b ^ f.d;
  const vf_uint any = f.a | f.b | f.c | f.d | f.a1 | f.b1 | f.c1 | f.d1;
  const vf_uint all = f.a & f.b & f.c & f.d & f.a1 & f.b1 & f.c1 & f.d1;
  f.active = any & ~all;
  return f;
}

/* The case index of the cell at bit i (bit c set when corner c is inside). */
VF_FN vf_int vf_fe_case(const FeWord* f, vf_int i) {
  return (vf_int)(VF_FE_BIT(f->a, i) | VF_FE_BIT(f->a1, i) << 1 | VF_FE_BIT(f->b, i) << 2 |
                  VF_FE_BIT(f->b1, i) << 3 | VF_FE_BIT(f->c, i) << 4 | VF_FE_BIT(f->c1, i) << 5 |
                  VF_FE_BIT(f->d, i) << 6 | VF_FE_BIT(f->d1, i) << 7);
}

/* Pass 2: (x-edge vertices, y-edge vertices, z-edge vertices, triangles) of cell row (Y, Z). */
VF_FN void vf_fe_row_counts(const VF_GLOBAL vf_uint* bits, const McParams* p, vf_int Y, vf_int Z,
                            vf_uint* counts) {
  vf_uint s[4];
  vf_fe_row_starts(p, Y, Z, s);
  vf_uint nx = 0, ny = 0, nz = 0, nt = 0;
  for (vf_int w = 0; w < p->row_words; ++w) {
    if (vf_fe_word_empty(bits, s, p->row_words, w)) continue;
    const FeWord f = vf_fe_word(bits, s, p->row_words, w);
    nx += vf_popcount(f.xa);
    ny += vf_popcount(f.ya);
    nz += vf_popcount(f.za);
    for (vf_uint m = f.active; m != 0u; m &= m - 1u)
      nt += vf_mc_tri_count[vf_fe_case(&f, vf_ctz(m))];
  }
  counts[0] = nx;
  counts[1] = ny;
  counts[2] = nz;
  counts[3] = nt;
}

/* The bases fe_emit needs (offsets: 4 per row and the totals after them, mc_scan.cl's
   layout): base = cell row (Y, Z)'s first x-, y-, z-edge vertex and first triangle; nb = the
   first x-edge vertex of rows (Y + 1, Z), (Y, Z + 1), (Y + 1, Z + 1), the first y-edge vertex
   of (Y, Z + 1) and the first z-edge vertex of (Y + 1, Z). A neighbour beyond the cells is
   padding, its edges never cross: the row's own offsets stand in. Returns 0 when the row has
   neither vertices nor triangles (the next row starts where it does), so it can be skipped. */
VF_FN vf_int vf_fe_row_bases(const VF_GLOBAL vf_uint* offsets, const McParams* p, vf_int Y,
                             vf_int Z, vf_uint* base, vf_uint* nb) {
  const vf_uint cy = (vf_uint)p->cells[1], r = (vf_uint)Y + cy * (vf_uint)Z;
  for (vf_int k = 0; k < 4; ++k) base[k] = offsets[4u * r + k];
  if (offsets[4u * r + 4u] == base[0] && offsets[4u * r + 7u] == base[3]) return 0;
  const int up = Y + 1 < p->cells[1], out = Z + 1 < p->cells[2];
  const vf_uint rb = up ? r + 1u : r, rc = out ? r + cy : r, rd = up && out ? r + cy + 1u : r;
  nb[0] = offsets[4u * rb];
  nb[1] = offsets[4u * rc];
  nb[2] = offsets[4u * rd];
  nb[3] = offsets[4u * rc + 1u];
  nb[4] = offsets[4u * rb + 2u];
  return 1;
}

/* Pass 3, vertices: each crossing of axis' mask in word w in x order, from index *next. */
VF_FN void vf_fe_row_vertices(const VF_GLOBAL float* vol, const McParams* p, vf_uint mask,
                              vf_int X0, vf_int Y, vf_int Z, vf_int axis, vf_uint* next,
                              VF_GLOBAL float* positions, VF_GLOBAL float* normals) {
  for (; mask != 0u; mask &= mask - 1u) {
    const vf_int cell[3] = {X0 + vf_ctz(mask), Y, Z};
    const vf_uint v = 3u * (*next)++;
    vf_mc_vertex(vol, p, cell, axis, positions + v, normals + v);
  }
}

/* Edge e of a cell (mc_tables.h's numbering) as one of the 8 edge rows the cells of a row
   touch (x-edges of rows a, b, c, d; y-edges of (Y, Z), (Y, Z + 1); z-edges of (Y, Z),
   (Y + 1, Z)), and whether it sits at X + 1 (the y- and z-edges with an odd index). */
VF_MC_TABLE unsigned char vf_fe_edge_row[12] = {0, 1, 2, 3, 4, 4, 5, 5, 6, 6, 7, 7};
VF_MC_TABLE unsigned char vf_fe_edge_next[12] = {0, 0, 0, 0, 0, 1, 0, 1, 0, 1, 0, 1};

/* The vertex of edge e of the cell at bit i of the word: its edge row's first vertex of the
   word plus the crossings of that row before the edge. */
#define VF_FE_EDGE_VERTEX(e) \
  (pre[vf_fe_edge_row[e]] + vf_popcount(masks[vf_fe_edge_row[e]] & upto[vf_fe_edge_next[e]]))

/* Pass 3 of cell row (Y, Z): base = the row's first x-, y-, z-edge vertex and first triangle
   (from the scan); rb, rc, rd: the first x-edge vertex of cell rows (Y + 1, Z), (Y, Z + 1),
   (Y + 1, Z + 1), yc: the first y-edge vertex of (Y, Z + 1), zb: the first z-edge vertex of
   (Y + 1, Z) (any value where that row is padding: its edges never cross). */
VF_FN void vf_fe_row_emit(const VF_GLOBAL float* vol, const VF_GLOBAL vf_uint* bits,
                          const McParams* p, vf_int Y, vf_int Z, const vf_uint* base,
                          const vf_uint* nb, VF_GLOBAL float* positions, VF_GLOBAL float* normals,
                          VF_GLOBAL vf_uint* indices) {
  vf_uint s[4];
  vf_fe_row_starts(p, Y, Z, s);
  const vf_int W = p->row_words;
  vf_uint vx = base[0], vy = base[1], vz = base[2], tri = base[3];
  /* Vertices before the current word on each of the 8 edge rows the cells touch:
     x-edges of rows a, b, c, d; y-edges of (Y, Z), (Y, Z + 1); z-edges of (Y, Z), (Y + 1, Z). */
  vf_uint pre[8] = {base[0], nb[0], nb[1], nb[2], base[1], nb[3], base[2], nb[4]};
  for (vf_int w = 0; w < W; ++w) {
    if (vf_fe_word_empty(bits, s, W, w)) continue; /* nothing in this word */
    const FeWord f = vf_fe_word(bits, s, W, w);
    vf_fe_row_vertices(vol, p, f.xa, 32 * w, Y, Z, 0, &vx, positions, normals);
    vf_fe_row_vertices(vol, p, f.ya, 32 * w, Y, Z, 1, &vy, positions, normals);
    vf_fe_row_vertices(vol, p, f.za, 32 * w, Y, Z, 2, &vz, positions, normals);
    const vf_uint masks[8] = {f.xa, f.xb, f.xc, f.xd, f.ya, f.yc, f.za, f.zb};
    const vf_int k1 = p->flip ? 2 : 1, k2 = 3 - k1; /* a mirroring affine swaps two corners */
    for (vf_uint m = f.active; m != 0u; m &= m - 1u) {
      const vf_int i = vf_ctz(m), cs = vf_fe_case(&f, i);
      /* Cells before this one (x-edges and the edges at X) or up to it (edges at X + 1). */
      const vf_uint upto[2] = {(1u << i) - 1u, (2u << i) - 1u};
      for (vf_int t = 0; t < vf_mc_tri_count[cs]; ++t) {
        const VF_CONSTANT signed char* te = &vf_mc_tri_edges[cs][3 * t];
        const vf_uint o = 3u * tri++;
        indices[o] = VF_FE_EDGE_VERTEX(te[0]);
        indices[o + 1] = VF_FE_EDGE_VERTEX(te[k1]);
        indices[o + 2] = VF_FE_EDGE_VERTEX(te[k2]);
      }
    }
    for (vf_int k = 0; k < 8; ++k) pre[k] += vf_popcount(masks[k]);
  }
}

#endif
