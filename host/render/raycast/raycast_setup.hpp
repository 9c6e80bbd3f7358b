// Internal to host/render: turns RenderSettings into the kernel's RaycastParams, the
// transfer-function tables and the build options, for the device path and the reference;
// and the packet kernel's choices and inputs (host/render/raycast_packet.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/raycast_shared.h"
#include "voxfuse/render.hpp"

namespace voxfuse::render_detail {

struct Setup {
  RaycastParams params{};
  std::vector<float> tf;  ///< (VF_RC_MAX_PROPS + 1) tables of VF_TF_SIZE rgba entries
  int slots = 0;          ///< property volumes sampled (the active ones)
  int grads = 0;          ///< gradient volumes sampled: 0, 1 (density) or slots (channels)
  bool density = false;   ///< material mode: the gradient is that of D = sum alpha_k p_k
  bool otf = false;       ///< gradients on the fly: no gradient volumes are read
  bool mags = false;      ///< P&GF: a float4 volume of the channels' |g| follows the gradients
  bool voids = false;     ///< channels with non-finite voxels (NaN in props: empty samples)
  bool colours = false;   ///< a user decision reads the materials' colours (red1, ...)
  std::string options;    ///< -D options of this variant
  std::string source;     ///< generated source put before kernels/raycast.cl (expressions)
  const DecisionExpr* expr = nullptr;  ///< Decision::Expression: the settings' tree
};

/// Checks settings against the property count and fills everything but gmin / gmax.
/// Throws Error with one line naming the bad setting.
Setup make_setup(const Grid& grid, int properties, const RenderSettings& settings);

/// The camera fields of RaycastParams (eye, forward, right, up, ortho; lights) that
/// settings give on grid: with vf_camera_ray, the world ray through a pixel (the viewer's
/// picking). A CameraFit::Occupied camera is fitted to the whole grid here (the occupancy
/// is the renderer's): the viewer pins its sphere. Throws Error as make_setup does on a bad
/// camera or light.
RaycastParams camera_params(const Grid& grid, const RenderSettings& settings);

/// Per-brick value ranges of every property volume, for empty-space skipping: bricks of
/// `brick` voxels a side, each range over the brick and an apron (what trilinear samples
/// inside the brick can read, with a voxel to spare on the lower side).
constexpr int kBrick = 8;  ///< empty-space skipping brick edge, voxels
struct BrickRanges {
  int brick = 0, props = 0;
  std::array<int, 3> bdims = {0, 0, 0};
  std::vector<float> minmax;  ///< [prop][brick][2]
};
BrickRanges brick_ranges(const Grid& grid, const float* planar, int props, int brick);

/// 1 for each brick where some sample may be visible under the setup's materials or
/// transfer functions, else 0; sets the setup's brick fields.
std::vector<uint8_t> occupancy(const BrickRanges& ranges, Setup& setup);

/// The bounding sphere of the voxel grid (centre in world mm, radius): what a
/// CameraFit::Grid camera frames.
std::array<double, 4> grid_sphere(const Grid& grid);

/// The sphere (centre in world mm, radius) about the centre of the occupied box that
/// occupancy() left in p, through the farthest corner of an occupied brick; none when no
/// brick is occupied.
std::optional<std::array<double, 4>> occupied_sphere(const Grid& grid, const BrickRanges& ranges,
                                                     const std::vector<uint8_t>& occ,
                                                     const RaycastParams& p);

/// Under CameraFit::Occupied, fits the camera (and depth cueing's default range) of s to the
/// occupied sphere of occ, when a brick is occupied; make_setup fitted the whole grid.
void fit_occupied(const Grid& grid, const RenderSettings& settings, const BrickRanges& ranges,
                  const std::vector<uint8_t>& occ, Setup& s);

/// Host versions of kernels/raycast_prep.cl (the reference and tests use them).
std::vector<float> density_reference(const RaycastParams& p, const std::vector<float>& planar);
std::vector<float> norm_reference(const RaycastParams& p, const std::vector<float>& planar);
std::vector<float> gradient_reference(const RaycastParams& p, const float* volume, int method);
std::vector<float> sobel_reference(const RaycastParams& p, const float* volume);

/// The kernel source of a setup (its generated decision source, then kernels/raycast.cl)
/// and its built kernel raycast_render, through the device's program cache.
std::string raycast_source(const Setup& s);
cl::Kernel raycast_kernel(Device& device, const Setup& s);
/// Kernel `name` of kernels/`file` built with `options`, after the setup's generated source
/// if it has one (both ray casters' path to the program cache).
cl::Kernel setup_kernel(Device& device, const Setup& s, const char* file, const char* name,
                        const std::string& options);

/// Rays per work item of the packet kernel (kernels/raycast_packet.cl) for this frame, 0 for
/// raycast_render: channels through their tables under the max (or proportional) OPP
/// decision, a fixed slot, a range table or an expression — PF-OPP, MF-OPP and CF-OPP (MF-OPP
/// with the cluster's surface) with a gradient per channel or the norm's; P&GF-OPP under the
/// same; PF-MPP, MF-MPP, SF-MPP and CF-MPP under the max, proportional, fixed or a user's
/// decision (common/packet_mix.h, CF-OPP's colour-reading decisions too) — or a first-paper
/// mode (composed, gradient-weighted, class decision, iso-surfaces) over the visible
/// materials, under every shading model (emission + absorption, Phong, emission only,
/// hybrid; point lights, attenuation and depth cueing), per-slot surfaces, gradients
/// precomputed or on the fly, buffers, on one grid or their own, every axis longer than one
/// voxel and 32-bit voxel indices; then RenderSettings::packet decides.
int packet_rays(const Setup& s, const RenderSettings& st, const DeviceInfo& d, bool images,
                size_t nvox);
/// The packet kernel's build options: rays per work item, shading, pipeline, slot count and
/// decision.
std::string packet_options(const Setup& s, int packet);
/// The packet kernel of a setup with `packet` rays per item (a decision expression's source
/// before kernels/raycast_packet.cl), through the device's program cache.
cl::Kernel packet_kernel(Device& device, const Setup& s, int packet);
/// The shading model's -D options, both kernels': VF_SHADING and Phong's extras that are on.
std::string shading_options(const RaycastParams& p);
/// The slots' tables planar, the packet kernel's layout: per slot VF_TF_SIZE reds, then
/// greens, blues and opacities, so an entry and the next are adjacent per channel; the
/// study's table (PF-MPP's) follows the last slot.
std::vector<float> packet_table(const Setup& s);
/// The property values as the device holds them when some are NaN or +-inf: those become
/// NaN in channels (a sample touching one is empty space, vf_sample_void) and 0 in
/// probability volumes (no material). Empty when every value is finite.
std::vector<float> device_values(const std::vector<float>& planar, bool materials);
/// The world-to-voxel and gradient transforms of p (w2v, g2w) for grid; throws Error for a
/// singular affine.
void grid_transforms(const Grid& grid, RaycastParams& p);

/// Property volumes on their own grids (host/render/raycast/own_grids.cpp): each volume's
/// grid, its float offset in the concatenated values (and its gradient volume's float4
/// offset, the same), and the map from reference voxels to its own voxels.
struct OwnGrids {
  std::vector<Grid> grids;
  std::vector<int64_t> at;
  std::vector<std::array<double, 12>> r2o;
  std::vector<bool> covers;        ///< the whole reference box lies inside the volume's box
  std::vector<bool> on_reference;  ///< the volume lies on the reference grid (within 1e-3 mm)
  int64_t values = 0;              ///< all volumes' voxels
};
/// The volumes' layout against the reference grid; throws Error when they hold 2^31 values
/// or more (the kernels' offsets are 32-bit) or an affine is singular.
OwnGrids own_grids(const Grid& reference, const std::vector<Grid>& grids);
/// Fills the slots' own_* fields from their volumes (active), sets own_grids and the
/// -D VF_OWN_GRIDS=1 option; the norm's gradient is then taken on the fly (its volume would
/// need every channel on one grid). Throws Error for the material modes and the iso mode,
/// whose probabilities lie on one grid.
void set_own_grids(const OwnGrids& own, Setup& s);
/// The parameters of volume k's own grid (dims, w2v, g2w), for its gradients.
RaycastParams own_volume_params(const RaycastParams& p, const OwnGrids& own, int k);
/// Per-brick value ranges on the reference grid's bricks, from each volume's own bricks
/// under the reference bricks' footprints (a footprint that leaves the volume's box adds
/// the 0 read there).
BrickRanges own_brick_ranges(const Grid& reference, const OwnGrids& own, const float* values,
                             int brick);

/// Sets gmin / gmax from the |G| components of a float4 gradient volume.
void set_gradient_range(RaycastParams& p, const std::vector<float>& grad4);

}  // namespace voxfuse::render_detail
