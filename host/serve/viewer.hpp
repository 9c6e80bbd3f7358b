// The interactive viewer's state (voxfuse serve): one scene document, the page's view
// settings applied to it, validated by the scene parser and rendered by a SceneRenderer whose
// volumes stay on the device while only settings change.
#pragma once

#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "serve/slicer.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/scene.hpp"

namespace voxfuse::serve {

/// Bounds on what a page may ask for (beyond them: Error, answered 400).
constexpr int kMaxSide = 2048;                ///< pixels per image side
constexpr size_t kMaxExpression = 2000;       ///< characters of a decision expression
constexpr size_t kMaxRequestBytes = 1 << 16;  ///< body of a request

/// How a frame travels: PNG (lossless, as the CLI writes it) or JPEG (a fifth of the bytes,
/// for previews while the camera moves).
enum class FrameFormat { Png, Jpeg };

struct Frame {
  std::vector<unsigned char> bytes;  ///< the encoded image
  std::string mime;                  ///< image/png or image/jpeg
  int width = 0, height = 0;
  double render_ms = 0, encode_ms = 0;
  long long samples = 0;
  int packet = 0;  ///< rays per work item of the packet kernel (0: one ray per item)
};

class Viewer {
 public:
  /// `scene`: a scene document whose paths are absolute (see absolute_paths); `name` names
  /// it in messages. Parsed once here (throws Error).
  Viewer(std::shared_ptr<Device> device, nlohmann::json scene, std::string name);
  /// What the page needs: the first cluster's objects and materials, the modes, decisions,
  /// shading models and gradient methods, the image size and the volume's bounding sphere.
  nlohmann::json info() const;
  /// The scene document with the page's view applied: camera, lights, shading and
  /// preferences (step, early termination, gradient, background) at the scene level, fusion
  /// and materials on the first cluster, size on the output. No key may name a file. Throws
  /// Error with the scene parser's one-line message when the result does not parse; *parsed
  /// (if given) gets the parsed scene.
  nlohmann::json apply(const nlohmann::json& view, Scene* parsed = nullptr) const;
  /// Renders a scene apply() made at 1 / downscale of its size (step doubled when > 1),
  /// encoded as `format`.
  Frame frame(const Scene& scene, int downscale, FrameFormat format = FrameFormat::Png);

  /// Channel `object`'s histogram (`bins` bins over its finite range) and the transfer
  /// function it renders with now (the scene's, or the default ramp) as points.
  nlohmann::json histogram(int object, int bins);

  /// The linked slices' grid, channels and materials (reads the volumes on first use).
  nlohmann::json slices_info();
  /// A slice of the first cluster (see Slicer::slice) as PNG.
  std::vector<unsigned char> slice_png(int plane, int64_t index, int channel,
                                       const SliceOverlay& overlay);
  /// The first opaque point under pixel (x, y) of `scene`'s full-size frame: where the
  /// accumulated opacity first passes the depth threshold (the renderer's depth), as
  /// {"hit": true, "depth_mm", "point" (world), and the voxel's probe} or {"hit": false}
  /// where the ray meets nothing opaque or leaves the grid. Renders that frame.
  nlohmann::json pick(const Scene& scene, int x, int y);
  /// The probe of a voxel, with "pixel": where its centre lies in `scene`'s full-size
  /// frame (null behind the camera).
  nlohmann::json probe(const Scene& scene, const std::array<int64_t, 3>& voxel);

 private:
  std::shared_ptr<Device> device_;
  nlohmann::json doc_;
  std::string name_;
  Scene parsed_;
  std::mutex render_;
  std::unique_ptr<SceneRenderer> renderer_;
  std::mutex slices_;
  std::unique_ptr<Slicer> slicer_;

  Slicer& slicer();                  // under slices_
  Grid slicer_grid();                // takes slices_
  void prepare(const Scene& scene);  // under render_: renderer_ takes scene's settings
};

/// Makes every file path of a scene document absolute against `base_dir` (objects' files and
/// string transfer functions, probability folders, study_tf files).
nlohmann::json absolute_paths(nlohmann::json scene, const std::string& base_dir);

/// The scene of `voxfuse serve CHANNELS... [--probs DIR]`: one cluster of the channels (and
/// the probabilities), in PF-OPP (or composed, with probabilities), as `voxfuse render`
/// starts.
nlohmann::json channels_scene(const std::vector<std::string>& channels, const std::string& probs);

}  // namespace voxfuse::serve
