/* Marching cubes, shared by the flying-edges pipeline (flying_edges.h: kernels/flying_edges.cl
   and its scalar reference) and the classic cell-by-cell reference (host/surfaces/
   mc_classic.cpp): the parameter struct, vertex placement with gradient normals, and the
   classic reference's cell classification and edge-to-vertex lookup.

   The volume is padded by one sample of `outside` (below iso) on every side, so a material
   that touches the border still gives a closed surface. Cells are indexed on the padded
   grid: cell (X, Y, Z), 0 <= X <= nx, has corner 0 at voxel (X - 1, Y - 1, Z - 1). Each cell
   owns the three edges leaving its corner 0 (along x, y, z); the vertices of a cell's owned
   edges are stored consecutively in that axis order, starting at vbase[cell]. */
#ifndef VOXFUSE_MC_SHARED_H
#define VOXFUSE_MC_SHARED_H

#include "mc_tables.h"
#include "portable.h"

typedef struct {
  vf_int dims[4];     /* nx, ny, nz, unused: the samples */
  vf_int cells[4];    /* nx + 1, ny + 1, nz + 1, unused: cells of the padded grid */
  vf_uint cell_count; /* product of cells[0..2] */
  vf_uint rows;       /* cell rows cells[1] * cells[2] (flying_edges.h's unit of work) */
  float iso;          /* inside: value >= iso */
  float outside;      /* value of the padding samples, below iso */
  vf_int flip;        /* 1 when the affine mirrors (det < 0): wind triangles the other way */
  vf_int row_words;   /* 32-bit words of inside bits per padded sample row (flying_edges.h) */
  vf_int unused[2];
  float affine[12];        /* voxel index -> world (mm): the rows of the 3x4 part */
  float normal_matrix[12]; /* inverse transpose of the linear part, rows (4th column unused) */
} McParams;

/* Sample (x, y, z) of the unpadded volume, `outside` beyond it. */
VF_FN float vf_mc_sample(const VF_GLOBAL float* vol, const McParams* p, vf_int x, vf_int y,
                         vf_int z) {
  if (x < 0 || y < 0 || z < 0 || x >= p->dims[0] || y >= p->dims[1] || z >= p->dims[2])
    return p->outside;
  return vol[x + (long)p->dims[0] * (y + (long)p->dims[1] * z)];
}

VF_FN void vf_mc_cell_coords(const McParams* p, vf_uint cell, vf_int* xyz) {
  xyz[0] = (vf_int)(cell % (vf_uint)p->cells[0]);
  xyz[1] = (vf_int)((cell / (vf_uint)p->cells[0]) % (vf_uint)p->cells[1]);
  xyz[2] = (vf_int)(cell / ((vf_uint)p->cells[0] * (vf_uint)p->cells[1]));
}

/* Classification in two passes, both plain loads along x with no per-cell branches (PoCL
   vectorises them across work items; a per-cell bounds-checked gather of 8 samples was 4x
   slower): the inside bit of every padded sample, then each cell's 8 bits. Scalars rather
   than McParams: copying the struct per work item cost PoCL more than the work itself. */

/* 1 when padded sample (X, Y, Z), 0 <= X <= nx + 1, is inside (value >= iso). */
VF_FN unsigned char vf_mc_inside(const VF_GLOBAL float* vol, vf_int nx, vf_int ny, vf_int nz,
                                 float iso, float outside, vf_int X, vf_int Y, vf_int Z) {
  const vf_int x = X - 1, y = Y - 1, z = Z - 1;
  const int in = x >= 0 && y >= 0 && z >= 0 && x < nx && y < ny && z < nz;
  const float v = in ? vol[x + (long)nx * (y + (long)ny * z)] : outside;
  return v >= iso ? 1 : 0;
}

/* The case index of cell (X, Y, Z): bit c set when corner c is inside. inside holds
   (cx + 1) x (cy + 1) x (cz + 1) padded samples; cx, cy are the cell counts along x, y. */
VF_FN vf_int vf_mc_case_of(const VF_GLOBAL unsigned char* inside, vf_int cx, vf_int cy, vf_int X,
                           vf_int Y, vf_int Z) {
  const long sy = cx + 1, sz = sy * (cy + 1);
  const long o = X + sy * Y + sz * Z;
  return inside[o] | inside[o + 1] << 1 | inside[o + sy] << 2 | inside[o + sy + 1] << 3 |
         inside[o + sz] << 4 | inside[o + sz + 1] << 5 | inside[o + sz + sy] << 6 |
         inside[o + sz + sy + 1] << 7;
}

/* 1 when the cell's owned edge along axis crosses the surface (corner 0 vs corner 1 << a). */
VF_FN vf_int vf_mc_owned_crossing(vf_int cs, vf_int axis) {
  return (cs ^ (cs >> (1 << axis))) & 1;
}

VF_FN vf_int vf_mc_vertex_count(vf_int cs) {
  return vf_mc_owned_crossing(cs, 0) + vf_mc_owned_crossing(cs, 1) + vf_mc_owned_crossing(cs, 2);
}

/* Central-difference gradient (index space) at voxel (x, y, z) of the padded volume. */
VF_FN void vf_mc_gradient(const VF_GLOBAL float* vol, const McParams* p, vf_int x, vf_int y,
                          vf_int z, float* g) {
  g[0] = 0.5f * (vf_mc_sample(vol, p, x + 1, y, z) - vf_mc_sample(vol, p, x - 1, y, z));
  g[1] = 0.5f * (vf_mc_sample(vol, p, x, y + 1, z) - vf_mc_sample(vol, p, x, y - 1, z));
  g[2] = 0.5f * (vf_mc_sample(vol, p, x, y, z + 1) - vf_mc_sample(vol, p, x, y, z - 1));
}

/* The same at linear index i, every neighbour inside the volume (no bounds checks). */
VF_FN void vf_mc_gradient_at(const VF_GLOBAL float* vol, long i, long sy, long sz, float* g) {
  g[0] = 0.5f * (vol[i + 1] - vol[i - 1]);
  g[1] = 0.5f * (vol[i + sy] - vol[i - sy]);
  g[2] = 0.5f * (vol[i + sz] - vol[i - sz]);
}

/* 1 when every sample the edge from volume sample (x, y, z) along axis reads (its two ends
   and their central differences) lies inside the volume: most edges. */
VF_FN vf_int vf_mc_edge_inside(const McParams* p, vf_int x, vf_int y, vf_int z, vf_int axis) {
  return x >= 1 && y >= 1 && z >= 1 && x + (axis == 0 ? 2 : 1) < p->dims[0] &&
         y + (axis == 1 ? 2 : 1) < p->dims[1] && z + (axis == 2 ? 2 : 1) < p->dims[2];
}

/* The vertex on the edge from volume sample (x, y, z) along axis, from the values v0, v1 and
   gradients g0, g1 at its ends: world position by linear interpolation of the crossing,
   normal = -gradient (out of the material) in world space. */
VF_FN void vf_mc_vertex_of(const McParams* p, vf_int x, vf_int y, vf_int z, vf_int axis, float v0,
                           float v1, const float* g0, const float* g1, VF_GLOBAL float* pos,
                           VF_GLOBAL float* nrm) {
  float n[3], m[3];
  const float t = (p->iso - v0) / (v1 - v0);
  float q[3] = {(float)x, (float)y, (float)z};
  q[axis] += t;
  VF_UNROLL for (vf_int i = 0; i < 3; ++i) n[i] = -(g0[i] + t * (g1[i] - g0[i]));
  /* A flat gradient (rare: a plateau beside the crossing) falls back to the edge direction,
     from the inside end to the outside end. */
  if (vf_fabs(n[0]) + vf_fabs(n[1]) + vf_fabs(n[2]) < 1e-12f) {
    n[0] = n[1] = n[2] = 0.0f;
    n[axis] = v0 >= p->iso ? 1.0f : -1.0f;
  }
  float len2 = 0.0f;
  VF_UNROLL for (vf_int r = 0; r < 3; ++r) {
    pos[r] = p->affine[4 * r] * q[0] + p->affine[4 * r + 1] * q[1] + p->affine[4 * r + 2] * q[2] +
             p->affine[4 * r + 3];
    m[r] = p->normal_matrix[4 * r] * n[0] + p->normal_matrix[4 * r + 1] * n[1] +
           p->normal_matrix[4 * r + 2] * n[2];
    len2 += m[r] * m[r];
  }
  const float inv = len2 > 0.0f ? 1.0f / vf_sqrt(len2) : 0.0f;
  VF_UNROLL for (vf_int r = 0; r < 3; ++r) nrm[r] = m[r] * inv;
}

/* The same for an edge inside the volume (vf_mc_edge_inside): plain loads at fixed strides. */
VF_FN void vf_mc_vertex_inside(const VF_GLOBAL float* vol, const McParams* p, vf_int x, vf_int y,
                               vf_int z, vf_int axis, VF_GLOBAL float* pos, VF_GLOBAL float* nrm) {
  const long sy = p->dims[0], sz = sy * p->dims[1];
  const long i = x + sy * y + sz * z, j = i + (axis == 0 ? 1 : axis == 1 ? sy : sz);
  float g0[3], g1[3];
  vf_mc_gradient_at(vol, i, sy, sz, g0);
  vf_mc_gradient_at(vol, j, sy, sz, g1);
  vf_mc_vertex_of(p, x, y, z, axis, vol[i], vol[j], g0, g1, pos, nrm);
}

/* The same for any edge, every sample bounds-checked (`outside` beyond the volume). */
VF_FN_COLD void vf_mc_vertex_bounded(const VF_GLOBAL float* vol, const McParams* p, vf_int x,
                                     vf_int y, vf_int z, vf_int axis, VF_GLOBAL float* pos,
                                     VF_GLOBAL float* nrm) {
  const vf_int bx = x + (axis == 0), by = y + (axis == 1), bz = z + (axis == 2);
  float g0[3], g1[3];
  vf_mc_gradient(vol, p, x, y, z, g0);
  vf_mc_gradient(vol, p, bx, by, bz, g1);
  vf_mc_vertex_of(p, x, y, z, axis, vf_mc_sample(vol, p, x, y, z), vf_mc_sample(vol, p, bx, by, bz),
                  g0, g1, pos, nrm);
}

/* The vertex on the owned edge along axis of cell (X, Y, Z): 3 floats each to pos and nrm. */
VF_FN void vf_mc_vertex(const VF_GLOBAL float* vol, const McParams* p, const vf_int* cell,
                        vf_int axis, VF_GLOBAL float* pos, VF_GLOBAL float* nrm) {
  const vf_int x = cell[0] - 1, y = cell[1] - 1, z = cell[2] - 1;
  if (vf_mc_edge_inside(p, x, y, z, axis))
    vf_mc_vertex_inside(vol, p, x, y, z, axis, pos, nrm);
  else
    vf_mc_vertex_bounded(vol, p, x, y, z, axis, pos, nrm);
}

/* Index of the vertex on edge e of a cell: it belongs to the cell at the edge's origin. */
VF_FN vf_uint vf_mc_edge_vertex(const VF_GLOBAL unsigned char* cases,
                                const VF_GLOBAL vf_uint* vbase, const McParams* p, vf_uint cell,
                                vf_int e) {
  const vf_int axis = e >> 2, j = e & 3;
  const vf_int b = axis == 0 ? 1 : 0, c = axis == 2 ? 1 : 2;
  vf_int o[3] = {0, 0, 0};
  o[b] = j & 1;
  o[c] = j >> 1;
  const vf_uint owner =
      cell + (vf_uint)o[0] + (vf_uint)p->cells[0] * ((vf_uint)o[1] + (vf_uint)p->cells[1] * o[2]);
  const vf_int cs = cases[owner];
  vf_uint rank = 0;
  for (vf_int k = 0; k < axis; ++k) rank += (vf_uint)vf_mc_owned_crossing(cs, k);
  return vbase[owner] + rank;
}

/* Triangle t of a cell of case cs, as three vertex indices wound outward in world space. */
VF_FN void vf_mc_triangle(const VF_GLOBAL unsigned char* cases, const VF_GLOBAL vf_uint* vbase,
                          const McParams* p, vf_uint cell, vf_int cs, vf_int t, vf_uint* tri) {
  for (vf_int k = 0; k < 3; ++k)
    tri[k] = vf_mc_edge_vertex(cases, vbase, p, cell, vf_mc_tri_edges[cs][3 * t + k]);
  if (p->flip) {
    const vf_uint s = tri[1];
    tri[1] = tri[2];
    tri[2] = s;
  }
}

#endif
