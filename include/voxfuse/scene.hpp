// Scene files: the second paper's hierarchy (scene -> clusters -> objects) in JSON, parsed
// and validated into plain structs before any device work, and rendered into one image
// (clusters composited in depth order, or each into its own viewport), as a turntable or
// with a quick preview (first paper 4.3.4).
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/study.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

/// Rendering preferences (the paper's prefvisgroup): inherited scene -> cluster -> object.
struct ScenePreferences {
  float step_vox = 0.5f;     ///< sample spacing in voxels
  float term_alpha = 0.99f;  ///< early termination threshold; > 1 disables it
  bool skip_empty = true;    ///< empty-space skipping
  double ref_mm = 0;         ///< opacity reference length; 0: the smallest spacing
  float depth_alpha = 0.5f;  ///< depth of a pixel = where accumulated opacity passes this
  std::array<float, 4> background = {0, 0, 0, 1};  ///< straight rgb + alpha
  /// The object preference "type of gradient vector calculation" (second paper), per cluster.
  GradientMethod gradient = GradientMethod::Sobel;
  bool gradient_on_the_fly = false;
  bool gradient_of_norm = false;       ///< several channels: one gradient of |v|
  Sampling sampling = Sampling::Auto;  ///< trilinear samples from buffers or 3D images
};

/// Shading of a cluster: the material model (Phong / surface, emission-absorption, emission
/// only, hybrid) with the lights in force and the shading function's options.
struct SceneShading {
  bool phong = true;  ///< the model is lit (Phong or hybrid)
  ShadingModel model = ShadingModel::Phong;
  float ka = 0.25f, kd = 0.75f, ks = 0.25f, shininess = 24;
  float hybrid_gradient = 0.1f;
  bool grey_value = false;  ///< "colour": "value" (grey) instead of "table"
  float depth_cue = 0;      ///< strength; 0: off
  double cue_near_mm = 0, cue_far_mm = 0;
  std::array<float, 3> attenuation = {1, 0, 0};
};

/// What every level resolves to after inheritance.
struct SceneView {
  Camera camera;
  std::vector<Light> lights = std::vector<Light>(1);  ///< default: one headlight
  ScenePreferences prefs;
  SceneShading shading;
};

/// One object of a cluster: a channel volume with its transfer function.
struct SceneObject {
  std::string name;
  std::string file;                    ///< resolved against the scene file's folder
  std::optional<TransferFunction> tf;  ///< absent: a ramp from the volume's median to p99
  /// A registration tool's affine composed into the volume's voxel-to-world (as
  /// --transform does; docs/inputs-outputs.md), and a FLIRT .mat's reference image; empty: none.
  std::string transform, transform_reference;
  float constant_opacity = -1;  ///< >= 0: the TF's opacity fixed at this where > 0
  /// Its material's surface coefficients: the object's "surface" block over the cluster's
  /// shading ka, kd, ks, shininess (field by field).
  Surface surface;
  SceneView view;  ///< inherited from its cluster (objects set none but "surface")
};

/// A pixel rectangle of the output image (x, y from the top left corner).
struct Viewport {
  int x = 0, y = 0, width = 0, height = 0;
};

/// One multimodal study: its objects (channels) or probability volumes, fused its own way.
struct SceneCluster {
  std::string name;
  std::string path;  ///< "clusters[i]", for messages
  std::vector<SceneObject> objects;
  std::string probabilities;            ///< folder; empty: none
  std::vector<std::string> prob_files;  ///< its prob_* / fraction_* files, in name order
  std::vector<Material> materials;      ///< one per prob file (material modes)
  std::vector<Surface> surfaces;        ///< one per prob file: "surface" over the shading's
  Fusion fusion = Fusion::Composed;
  Decision decision = Decision::MaxProperty;
  std::vector<float> weights;
  int fixed_index = 0;
  DecisionExpr expression;                   ///< Decision::Expression
  RangeTable ranges;                         ///< Decision::Ranges
  std::optional<TransferFunction> study_tf;  ///< PF-MPP / P&GF-MPP; absent: object 0's
  SceneView view;
  bool own_camera = false;           ///< the cluster sets a camera block itself
  std::optional<Viewport> viewport;  ///< its own rectangle of the output image
  /// Objects on their own grids in one world frame are resampled onto one reference grid
  /// (reference_grid's spec: an object's file, name or 1-based number, finest or mm=X;
  /// empty: the finest), with this interpolation; same_frame as --same-frame.
  std::string grid, interpolation = "trilinear";
  bool same_frame = false;
  /// The objects and the probabilities are read as one study whichever the fusion renders
  /// (`voxfuse render` given both): they must share one grid or lie in one world frame, and
  /// the reference grid is chosen among them all, objects first.
  bool one_study = false;
  /// Composed, after the objects' own, into the volumes they name among those read together
  /// (a file, name or 1-based number, as --transform's VOLUME).
  std::vector<VolumeTransform> transforms;
  /// One per prob file, or none: the material's opacity comes from how deep its probability
  /// lies in the study (grade_opacities_by_depth among the marked visible materials).
  std::vector<bool> depth_graded;
  float iso = 0.5f;  ///< Fusion::Iso: the surface value of each probability
};

struct Scene {
  std::string path;  ///< the file, as named in messages; empty: errors name no scene or cluster
  int width = 512, height = 512;
  std::string output;  ///< output.file resolved against the scene's folder; may be empty
  SceneView view;      ///< scene-level camera, lights, preferences, shading
  std::vector<SceneCluster> clusters;
};

/// Parses and validates a scene (files must exist; transfer functions are parsed). `where`
/// names the source in errors ("scene.json: clusters[0].fusion.method: unknown method
/// \"PFX\""); relative paths are resolved against `base_dir`. Throws Error.
Scene parse_scene(const std::string& json_text, const std::string& where,
                  const std::string& base_dir);
/// The same from a file (relative paths against its folder).
Scene read_scene(const std::string& path);

/// The default material of a tissue: the phantom's colours for its tissue names, else
/// palette colour k at opacity 0.2 ("background" transparent).
Material default_material(const std::string& tissue, int k);
/// Grades the opacity of the materials marked in `graded` (palette defaults) by how deep
/// their probability lies in the study, so the inner classes show through the outer ones:
/// each volume's probability-weighted mean distance (voxels, 6-connected) from outside the
/// region where the probabilities sum to at least 0.5 orders them, the outermost at opacity
/// 0.02 and the innermost at 0.3, geometric between. `planar` holds the `count` probability
/// volumes of mats on grid g. Fewer than two graded materials are left as they are.
void grade_opacities_by_depth(const Grid& g, const float* planar, int count,
                              const std::vector<bool>& graded, std::vector<Material>* mats);
/// A default channel TF: transparent below the median non-zero value, rising to opacity
/// 0.2 at the 99th percentile, in hue k. With `within`, over the voxels of v inside that
/// grid's voxel box (a channel on its own grid: those the rays on `within` can reach).
TransferFunction default_transfer_function(const Volume& v, int k, const Grid* within = nullptr);

/// The camera of frame `frame` of an `frames`-frame turntable: the azimuth advanced by
/// 360 * frame / frames degrees (look-at cameras: the eye turned about the target around +z).
Camera turntable_camera(const Camera& c, int frame, int frames);

/// Composites layers (straight RGBA with depth, same size) per pixel back to front by their
/// depth (+inf: farthest) over a straight background. Layers without depth count as +inf.
Image composite_by_depth(const std::vector<const Image*>& layers,
                         const std::array<float, 4>& background);

/// The grid a study's rays march and how its volumes meet it.
struct RayGrid {
  Grid reference;           ///< the grid the rays march
  bool per_volume = false;  ///< the channels are sampled on their own grids (not resampled)
  bool resampled = false;   ///< the volumes were resampled onto `reference`
};

/// Decides how a study is ray-cast, as `voxfuse render`, scene clusters and the Python
/// Renderer do: channels on their own grids in one world frame are sampled there by the ray
/// caster (trilinear `method`), rays marching the reference grid `spec` names (reference_grid's;
/// "": the finest); probabilities (`materials`), sinc interpolation, and a reference grid named
/// for volumes on one grid have `study` resampled onto it on the device first. Throws Error.
RayGrid ray_grid(Device& device, Study& study, bool materials, Interpolation method,
                 const std::string& spec);

/// The cluster's volumes `files` (its objects' or probability files) as one study on one
/// grid: on one grid as they are; on their own grids in one world frame (the objects'
/// transforms composed in first), resampled on the device onto the cluster's reference grid
/// (`grids.reference`; default the finest volume), or onto `onto` when given. Throws Error.
/// (The scene renderer itself samples channels on their own grids without resampling; the
/// viewer's slices and material clusters take this study.)
Study cluster_study(Device& device, const SceneCluster& c, const std::vector<std::string>& files,
                    const Grid* onto = nullptr);

/// How a scene is rendered this time.
struct SceneRenderOptions {
  int frame = 0, frames = 1;  ///< turntable position (frames = 1: the scene's cameras)
  int downscale = 1;          ///< preview: size / downscale, step * 2 when > 1
};

/// `st` for one frame: the turntable's camera, and under a preview the size divided by the
/// downscale (at least 1 pixel) and the step doubled.
RenderSettings frame_settings(RenderSettings st, const SceneRenderOptions& options);

/// Uploads each cluster's volumes once and renders the scene with any options.
class SceneRenderer {
 public:
  SceneRenderer(std::shared_ptr<Device> device, const Scene& scene);
  ~SceneRenderer();
  Image render(const SceneRenderOptions& options = {});
  /// Takes another scene's settings (camera, fusion, materials, shading, size, ...) without
  /// reading or uploading volumes again, when each of its clusters reads the same volumes as
  /// this renderer's (the same files; in material modes, the same visible materials).
  /// Returns false, changing nothing, otherwise.
  bool update(const Scene& scene);
  /// Device time and samples of the last render, summed over clusters.
  const RenderStats& last_stats() const { return stats_; }
  /// The settings cluster i renders with under `options` (its size is its viewport's or
  /// the image's).
  RenderSettings settings(size_t cluster, const SceneRenderOptions& options) const;
  /// The sphere cluster i's CameraFit::Occupied camera frames (VolumeRenderer::
  /// occupied_sphere; the clusters that share the whole frame frame the smallest sphere
  /// around theirs, so that they stay aligned).
  std::optional<std::array<double, 4>> occupied_sphere(size_t cluster) const;
  /// The grid cluster i's rays march and how its volumes met it (ray_grid).
  const RayGrid& grid(size_t cluster) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  RenderStats stats_;
};

}  // namespace voxfuse
