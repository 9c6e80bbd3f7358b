// Direct volume rendering of aligned property volumes by ray casting: the first paper's
// transfer functions over tissue probabilities (composed, gradient-weighted, class decision)
// and the second paper's nine fusion methods over raw channels, with Phong shading, on the
// device (kernels/raycast.cl) and as a scalar reference for the tests.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/fusion_table.h"
#include "voxfuse/decision.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/material.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

/// The per-sample pipeline, one enumerator per row of kernels/common/fusion_table.h (its
/// value is the kernels' VF_FUSION id). The first three and Iso read probability volumes and
/// materials; the other nine (the second paper's names) channels and their transfer functions.
enum class Fusion {
#define VF_FUSION_ENUMERATOR(ID, Enum, ...) Enum = VF_FUSION_##ID,
  VF_FUSION_TABLE(VF_FUSION_ENUMERATOR)
#undef VF_FUSION_ENUMERATOR
};
/// A row of the fusion table (kernels/common/fusion_table.h documents the columns).
struct FusionInfo {
  Fusion fusion;
  const char* name;  ///< "composed", "gradient", "class", "PF-OPP", ... "CF-MPP", "iso"
  int objects;       ///< VF_FO_MATERIALS or VF_FO_CHANNELS
  int combine;       ///< VF_FC_NONE, VF_FC_OPP or VF_FC_MPP
  int key;           ///< VF_FK_*: what max and proportional compare
  unsigned reads;    ///< DecisionInputKind bits a user decision may read
  int grads;         ///< VF_FG_NONE, VF_FG_LIT or VF_FG_ALWAYS
  bool study_tf;     ///< the fused property goes through RenderSettings::study_tf
};
/// The row of f; throws Error for a value that is no row.
const FusionInfo& fusion_info(Fusion f);
const char* fusion_name(Fusion f);
/// Parses a fusion name (case-insensitive, '-', '_' and '&' optional); throws Error.
Fusion parse_fusion(const std::string& name);
/// The table's names of the given objects (VF_FO_*; -1: all), "a, b, c or d".
std::string fusion_names(int objects = -1);
/// True for the modes that read probabilities and materials (the first paper's and Iso).
bool is_material_mode(Fusion f);

/// How OPP picks one input and MPP weights them (docs/fusion.md "Decision functions").
enum class Decision {
  MaxProperty,   ///< OPP argmax; MPP one-hot of the argmax
  Proportional,  ///< MPP w_i = x_i / sum x; OPP as MaxProperty
  Fixed,         ///< OPP `fixed_index`; MPP `weights` (normalised to sum 1)
  Expression,    ///< `expression`, compiled into the kernel (voxfuse/decision.hpp)
  Ranges         ///< the range table `ranges` (the second paper's Eqs. 6-7)
};
const char* decision_name(Decision d);
Decision parse_decision(const std::string& name);
/// True for the five MPP methods (their decision returns weights).
bool is_mpp(Fusion f);
/// The DecisionInputKind bits a method's decision can read: PF p, m; P&GF p, g, m; MF, SF
/// and CF p, m, a and the colour channels (the materials' opacity and colour, in CF those
/// of the shaded colours). The first paper's modes and iso take no decision (0).
unsigned decision_inputs(Fusion f);

/// A 1D piecewise-linear colour + opacity transfer function over one channel's values.
struct TransferFunction {
  struct Point {
    float value;
    std::array<float, 4> rgba;  ///< straight colour and opacity (per ref_mm)
  };
  std::vector<Point> points;  ///< sorted by value; constant beyond the ends
  /// The rgba at v (exact piecewise-linear evaluation; the kernel uses a 256-entry table).
  std::array<float, 4> eval(float v) const;
};

/// Reads a transfer function from JSON text: voxfuse's {"points": [[value, r, g, b, a], ...]}
/// or a ParaView colour-map preset ({"RGBPoints": [x, r, g, b, ...], "Points": [x, alpha,
/// mid, sharp, ...]}, or a list holding one), whose colour and opacity are merged on the union
/// of their breakpoints (opacity 1 where a preset has none). `where` names the source in
/// errors. Throws Error.
TransferFunction parse_transfer_function(const std::string& json_text, const std::string& where);
/// The same from a file.
TransferFunction read_transfer_function(const std::string& path);

/// What a fitted camera frames (a sphere, so that orbiting keeps the scale): the region some
/// sample of the frame may be visible in (the bricks of empty-space skipping that are
/// occupied under its materials or transfer functions: the sphere about their box's centre
/// through their farthest corner; the whole grid when none is occupied), the whole voxel
/// grid (its bounding sphere), or a given sphere.
enum class CameraFit { Occupied, Grid, Sphere };

/// The first view of channels given without a scene file (`voxfuse render`, `voxfuse
/// serve`): anterior, from the subject's right and a little above (superior up).
constexpr double kFirstViewAzimuth = 150, kFirstViewElevation = 20;

/// Orbit camera around the centre of the fitted region (azimuth about world +z, 0 = looking
/// along +y), or eye / look-at / up when `look_at` is set; perspective or orthographic.
struct Camera {
  double azimuth_deg = 0, elevation_deg = 0;
  /// 0: the distance at which the fitted region's bounding sphere fills the view
  double distance_mm = 0;
  double fov_deg = 30;  ///< vertical field of view (perspective)
  bool orthographic = false;
  double ortho_height_mm = 0;  ///< visible height (orthographic); 0: fit the volume
  double zoom = 1;             ///< > 1 magnifies a fitted view (distance or height / zoom)
  bool look_at = false;
  std::array<double, 3> eye = {0, 0, 0}, target = {0, 0, 0}, up = {0, 0, 1};
  CameraFit fit = CameraFit::Occupied;
  std::array<double, 4> fit_sphere = {0, 0, 0, 1};  ///< CameraFit::Sphere: centre (mm), radius
};

/// A directional light, direction toward the light in the camera frame (x right, y up, z
/// toward the viewer), so the default is a headlight; or a point light at `position` (mm in
/// the camera frame, origin at the eye or, orthographic, the image-plane centre).
struct Light {
  std::array<float, 3> direction = {0, 0, 1};
  std::array<float, 3> colour = {1, 1, 1};
  bool point = false;
  std::array<float, 3> position = {0, 0, 0};
};

/// The shading function's model (docs/fusion.md "Shading functions"; the second paper's
/// materials): emission + absorption (volume), Phong (surface), emission only (additive,
/// nothing absorbed), hybrid (surface + volume: lit where |g| is large, emission inside).
enum class ShadingModel { EmissionAbsorption, Phong, EmissionOnly, Hybrid };
const char* shading_model_name(ShadingModel m);
/// "emission-absorption" (or "volume"), "phong" (or "surface"), "emission", "hybrid".
ShadingModel parse_shading_model(const std::string& name);

/// Where trilinear samples come from: buffers (interpolated in the kernel) or read-only 3D
/// images (the device's filtering). Auto: images on a GPU or accelerator with image support
/// where the variant allows them, buffers on CPU devices (PoCL emulates images in software,
/// so there buffers are the fast path). Images do not serve the iso mode or gradients on the
/// fly: Images refuses them, Auto takes buffers.
enum class Sampling { Auto, Buffers, Images };
const char* sampling_name(Sampling s);
/// "auto", "buffers" or "images".
Sampling parse_sampling(const std::string& name);

/// How gradients are computed, per voxel (precomputed) or per sample (on the fly).
enum class GradientMethod { Sobel, Central, Forward, Backward };
const char* gradient_method_name(GradientMethod m);
GradientMethod parse_gradient_method(const std::string& name);

/// Phong's surface coefficients of one material (docs/fusion.md "Notation": a material m_i =
/// classify_i(v_i) carries its own k_a, k_d, k_s and shininess).
struct Surface {
  float ka = 0.25f, kd = 0.75f, ks = 0.25f, shininess = 24;
};

struct RenderSettings {
  int width = 512, height = 512;
  Camera camera;
  Fusion fusion = Fusion::Composed;
  Decision decision = Decision::MaxProperty;
  std::vector<float> weights;         ///< Fixed MPP weights, one per property volume
  int fixed_index = 0;                ///< Fixed OPP choice (property volume index)
  DecisionExpr expression;            ///< Decision::Expression (parsed for this method)
  RangeTable ranges;                  ///< Decision::Ranges
  std::vector<Material> materials;    ///< material modes: one per property volume
  std::vector<TransferFunction> tfs;  ///< fusion modes: one per property volume
  TransferFunction study_tf;          ///< PF-MPP / P&GF-MPP: the fused value's TF
  bool shading = true;                ///< `model`, else emission + absorption whatever `model` says
  ShadingModel model = ShadingModel::Phong;
  float ka = 0.25f, kd = 0.75f, ks = 0.25f, shininess = 24;
  /// Per-material surface coefficients, one per property volume (finite, >= 0, shininess >
  /// 0); empty: every material has ka, kd, ks, shininess above. How each method shades with
  /// them: README "Modes" (the chosen material's, or mixed by the decision's weights).
  std::vector<Surface> surfaces;
  float hybrid_gradient = 0.1f;  ///< Hybrid: |g| (per mm) at which a sample is all surface
  std::vector<Light> lights = {Light{}};
  /// Light attenuation att(d) = 1 / (a + b d + c d^2), d in mm: to a point light, or the
  /// sample's depth for a directional one. {1, 0, 0}: off.
  std::array<float, 3> attenuation = {1, 0, 0};
  /// Depth cueing: the colour blends toward the background by depth_cue * clamp((depth -
  /// near) / (far - near), 0, 1), depth along the view direction. 0: off; near = far = 0:
  /// the camera's fitted region's bounding sphere.
  float depth_cue = 0;
  double cue_near_mm = 0, cue_far_mm = 0;
  bool grey_value = false;  ///< value shading: grey (v, v, v) for the colour table's colour
  /// Constant opacity per property volume (< 0: off): a transfer function's opacity becomes
  /// this wherever it is above 0; a material's opacity becomes it.
  std::vector<float> constant_opacity;
  GradientMethod gradient = GradientMethod::Sobel;
  bool gradient_on_the_fly = false;  ///< per sample from neighbours, no gradient volumes
  bool gradient_of_norm = false;     ///< channels: one gradient of |v|, not one per channel
  float step_vox = 0.5f;             ///< sample spacing in voxels
  double ref_mm = 0;                 ///< opacity reference length; 0: the smallest voxel spacing
  float term_alpha = 0.99f;          ///< early termination threshold; > 1 disables it
  bool skip_empty = true;            ///< empty-space skipping over 8-voxel bricks (device only)
  float depth_alpha = 0.5f;          ///< depth = first sample where accumulated alpha passes this
  float class_slope = 0.25f;         ///< dp/dvoxel giving a class-decision sample full opacity
  std::array<float, 4> background = {0, 0, 0, 1};
  float iso = 0.5f;   ///< Iso: the surface value of each visible material's probability
  int iso_steps = 5;  ///< Iso: bisection steps refining each crossing (then a linear zero)
  Sampling sampling = Sampling::Auto;  ///< device only: buffers or 3D images
  /// Device only: rays per work item of the packet kernel (kernels/raycast_packet.cl), which
  /// serves the single-volume pipeline (one slot through its transfer function, emission +
  /// absorption or Phong with directional lights, precomputed gradients, buffers). -1: 16 on
  /// a CPU device, where one ray per work item runs in scalar code, and none elsewhere; 0:
  /// never; 8 or 16: whenever the pipeline allows. Other pipelines cast one ray per item.
  int packet = -1;
};

/// What a render did: samples taken and time on the device.
struct RenderStats {
  double ms = 0;
  long long samples = 0;
  bool images = false;  ///< the frame sampled 3D images (else buffers)
  int packet = 0;       ///< rays per work item of the packet kernel (0: raycast_render)
};

/// Uploads K planar property volumes (x fastest, volume after volume) once, then renders
/// them with any settings. Density and gradients are recomputed only when what they depend
/// on (the material opacities, the kind of mode) changes.
class VolumeRenderer {
 public:
  VolumeRenderer(std::shared_ptr<Device> device, const Grid& grid, const std::vector<float>& planar,
                 int properties);
  /// Channels on their own grids in one world frame, uploaded as they are (no resampling):
  /// rays march the reference grid (its box clips them, its bricks skip empty space) and each
  /// sample reads every channel trilinearly in its own voxels through its own
  /// world-to-voxel transform, 0 outside its voxel box; gradients are computed on each
  /// channel's own grid. The nine fusion methods only (probabilities lie on one grid).
  /// Volumes on the reference grid itself (within 1e-3 mm) render as the planar form does.
  VolumeRenderer(std::shared_ptr<Device> device, const Grid& reference,
                 const std::vector<Volume>& volumes);
  ~VolumeRenderer();
  Image render(const RenderSettings& settings);
  const RenderStats& last_stats() const { return stats_; }
  /// The sphere (centre in world mm, radius) a CameraFit::Occupied camera frames under these
  /// settings, or none when no brick is occupied (it then frames the grid).
  std::optional<std::array<double, 4>> occupied_sphere(const RenderSettings& settings) const;
  const Grid& grid() const;
  /// True when the channels lie on their own grids (the second constructor, grids differing).
  bool own_grids() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  RenderStats stats_;
};

/// Removes the transparent materials (opacity 0) and their volumes from two parallel lists,
/// so a renderer built from them neither reads, uploads nor samples those volumes; keeps both
/// lists when every material is transparent (rendering then says so).
void drop_transparent(std::vector<std::string>& volumes, std::vector<Material>& materials);

/// The scalar C++ reference of raycast_render (same shared per-sample functions).
Image render_reference(const Grid& grid, const std::vector<float>& planar, int properties,
                       const RenderSettings& settings, RenderStats* stats = nullptr);
/// The same for channels on their own grids, rays on the reference grid (as the second
/// VolumeRenderer constructor).
Image render_reference(const Grid& reference, const std::vector<Volume>& volumes,
                       const RenderSettings& settings, RenderStats* stats = nullptr);

}  // namespace voxfuse
