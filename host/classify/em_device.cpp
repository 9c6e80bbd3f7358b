// The EM kernels on the device (kernels/em_estep.cl, em_labels.cl). The study lives there in
// a padded box, one plane per channel plus a mask plane, and the posteriors in two sets of K
// planes used in turn; per iteration only the K class parameters go down and one row of sums
// per work group comes back.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "classify/em_internal.hpp"
#include "core/parallel.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::em {
namespace {

static_assert(sizeof(EmClass) == 4 * (VF_EM_MAX_CHANNELS + VF_EM_TRI + 4), "EmClass layout");
static_assert(sizeof(EmParams) == 4 * (8 + 3 * VF_EM_STENCIL_ROWS + 1), "EmParams layout");

int weighting_code(Weighting w) {
  switch (w) {
    case Weighting::Paper:
      return VF_WEIGHT_PAPER;
    case Weighting::Prior:
      return VF_WEIGHT_PRIOR;
    case Weighting::Potts:
      return VF_WEIGHT_POTTS;
    default:
      return VF_WEIGHT_NONE;
  }
}

int stats_per_class(int n, Covariance cov) {
  return 1 + n + (cov == Covariance::Diagonal ? n : n * (n + 1) / 2);
}

// Bit k set: class k is a mixel class, whose statistics em_estep sums as r only.
unsigned weight_only_bits(int K, int outlier, int mixes) {
  const int first = K - mixes - (outlier >= 0 ? 1 : 0);
  unsigned bits = 0;
  for (int k = first; k < first + mixes; ++k) bits |= 1u << k;
  return bits;
}

// Vector width: 16 floats where the device prefers wide vectors (AVX-512 CPUs), else 8.
int vector_width(Device& d) {
  const auto w = d.device().getInfo<CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT>();
  return w >= 16 ? 16 : 8;
}

// The study's planes in the box layout of DeviceEm (plane floats per plane, guard floats
// before each, rows rows).
std::shared_ptr<EmPlanes> make_planes(Device& device, const Data& d, size_t plane, size_t guard,
                                      size_t rows) {
  const int n = d.n;
  auto out = std::make_shared<EmPlanes>();
  // The normalised channels and the mask, scattered into their planes where they are mapped
  // (on a CPU device the buffers' own memory: no staging copy of them on the host).
  out->x = device.buffer(CL_MEM_READ_WRITE, plane * n * 4, "EM channel planes");
  out->mask = device.buffer(CL_MEM_READ_ONLY, plane * 4, "EM mask plane");
  cl_guard("uploading the EM channel and mask planes", [&] {
    auto& q = device.queue();
    auto map = [&](cl::Buffer& b, size_t floats) {
      return static_cast<float*>(
          q.enqueueMapBuffer(b, CL_TRUE, CL_MAP_WRITE_INVALIDATE_REGION, 0, floats * 4));
    };
    float* x = map(out->x, plane * n);
    float* mask = map(out->mask, plane);
    std::fill(x, x + plane * n, 0.0f);
    std::fill(mask, mask + plane, 0.0f);
    parallel_slabs(d.voxels, [&](int64_t v0, int64_t v1) {
      for (int64_t v = v0; v < v1; ++v) {
        const size_t b = guard + static_cast<size_t>(d.box_index[v]);
        for (int c = 0; c < n; ++c) x[c * plane + b] = d.x[v * n + c];
        mask[b] = 1.0f;
      }
    });
    q.enqueueUnmapMemObject(out->x, x);
    q.enqueueUnmapMemObject(out->mask, mask);
    q.finish();
  });
  // Each row's span [first, end) of vectors holding mask voxels, so rows skip their empty
  // ends (most of the box around a brain) without reading the mask there.
  const int W = vector_width(device);
  std::vector<cl_int2> span(rows, cl_int2{{0, 0}});
  for (int64_t v = 0; v < d.voxels; ++v) {
    const int64_t i = d.box_index[v], r = i / d.box_dims[0];
    const cl_int x = static_cast<cl_int>(i % d.box_dims[0]);
    cl_int2& s = span[r];
    const cl_int lo = x / W * W, hi = (x / W + 1) * W;
    if (s.s[0] == s.s[1]) s = cl_int2{{lo, hi}};
    s.s[0] = std::min(s.s[0], lo);
    s.s[1] = std::max(s.s[1], hi);
  }
  out->span = device.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, rows * sizeof(cl_int2),
                            "EM row spans", span.data());
  out->voxel = device.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, d.box_index.size() * 4,
                             "EM voxel indices", const_cast<int32_t*>(d.box_index.data()));
  return out;
}

}  // namespace

DeviceEm::DeviceEm(Device& device, const Data& d, int K, Covariance cov,
                   const NeighbourhoodOptions& nb, int outlier, int mixes,
                   std::shared_ptr<EmPlanes> planes, int capacity)
    : device_(device), d_(d), K_(K), cov_(cov), nb_(nb), outlier_(outlier), mixes_(mixes) {
  if (K < 1 || K > VF_EM_MAX_CLASSES)
    throw Error("classify: " + std::to_string(K) + " classes asked for (1 to " +
                std::to_string(VF_EM_MAX_CLASSES) + " supported)");
  const int n = d.n, columns = K * stats_per_class(n, cov) + 1;
  // Box layout: a guard of one row-alignment on each side of every plane covers the widest
  // vector and the -1 x offset of the first voxel.
  guard_ = VF_EM_ROW_ALIGN;
  plane_ = static_cast<size_t>(d.box_voxels()) + 2 * guard_;
  rows_ = static_cast<size_t>(d.box_dims[1] * d.box_dims[2]);
  group_ = 32;
  while (group_ > 1 && group_ * columns * 4 > 32768) group_ /= 2;  // local terms fit in 32 KiB
  // Every buffer of the stage, checked against the device's limits before the first one
  // (the posterior sets only where they are made here).
  const bool take_over = planes && planes->post_capacity >= K;
  const int sets_of = take_over ? 0 : std::max(K, capacity);
  device.require_memory("classify",
                        {{"EM channel planes", uint64_t(plane_) * n * 4},
                         {"EM mask plane", uint64_t(plane_) * 4},
                         {"EM posterior planes", uint64_t(plane_) * sets_of * 4},
                         {"EM posterior planes (second set)", uint64_t(plane_) * sets_of * 4},
                         {"EM voxel indices", uint64_t(d.box_index.size()) * 4},
                         {"EM row spans", uint64_t(rows_) * sizeof(cl_int2)}});

  if (planes) {
    planes_ = std::move(planes);
    if (planes_->raw.get() != nullptr)  // no field until one is applied again
      cl_guard("restoring the uncorrected channels", [&] {
        device.queue().enqueueCopyBuffer(planes_->raw, planes_->x, 0, 0, plane_ * n * 4);
      });
  } else {
    planes_ = make_planes(device, d, plane_, guard_, rows_);
  }
  if (!take_over) {
    for (auto& p : planes_->post)
      p = device.buffer(CL_MEM_READ_WRITE, plane_ * sets_of * 4, "EM posterior planes");
    planes_->post_capacity = sets_of;
    planes_->post_zeroed = 0;
  }
  for (int i = 0; i < 2; ++i) post_[i] = planes_->post[i];
  classes_ = device.buffer(CL_MEM_READ_ONLY, sizeof(EmClass) * K, "EM class parameters");
  params_ = device.buffer(CL_MEM_READ_ONLY, sizeof(EmParams), "EM parameters");

  // Programs: -D specialisations per channel count, class count, covariance and weighting.
  const int w = weighting_code(nb.weighting);
  const Neighbourhood stencil = w != VF_WEIGHT_NONE ? neighbourhood(d, nb) : Neighbourhood{};
  // The stencil by neighbour row (dy, dz): centre (dx = 0) and side (dx = +-1) weights, and
  // which rows have any, so the kernel loads only those.
  EmParams p{};
  int rows_c = 0, rows_s = 0;
  for (int r = 0; r < VF_EM_STENCIL_ROWS; ++r)
    p.row_offset[r] = static_cast<vf_int>((r % 3 - 1) * d.box_dims[0] +
                                          (r / 3 - 1) * d.box_dims[0] * d.box_dims[1]);
  for (size_t j = 0; j < stencil.offset.size(); ++j) {
    const auto [dx, dy, dz] = stencil.step[j];
    const int r = (dy + 1) + 3 * (dz + 1);
    if (dx == 0) {
      p.centre[r] = stencil.weight[j];
      rows_c |= 1 << r;
    } else if (dx == -1) {
      p.side[r] = stencil.weight[j];
      rows_s |= 1 << r;
    }
  }
  for (size_t j = 0; j < stencil.offset.size(); ++j)  // the kernel needs x-symmetric stencils
    if (stencil.step[j][0] == 1) {
      const int r = (stencil.step[j][1] + 1) + 3 * (stencil.step[j][2] + 1);
      if (!(rows_s & (1 << r)) || p.side[r] != stencil.weight[j])
        throw Error("classify: internal: neighbourhood not symmetric in x");
    }
  const int W = vector_width(device);
  // Denormals may be flushed: the posteriors avoid them (vf_em_normalise), and this lets the
  // device flush the rare product that still underflows instead of taking a slow path.
  estep_options_ = "-cl-denorms-are-zero -DVF_N=" + std::to_string(n) +
                   " -DVF_K=" + std::to_string(K) +
                   " -DVF_DIAG=" + (cov == Covariance::Diagonal ? "1" : "0") +
                   " -DVF_W=" + std::to_string(W) + " -DVF_OUTLIER=" + std::to_string(outlier + 1) +
                   " -DVF_WEIGHT_ONLY=" + std::to_string(weight_only_bits(K, outlier, mixes));
  weighted_options_ = w == VF_WEIGHT_NONE ? ""
                                          : " -DVF_WEIGHTING=" + std::to_string(w) +
                                                " -DVF_ROWS_C=" + std::to_string(rows_c) +
                                                " -DVF_ROWS_S=" + std::to_string(rows_s);
  set_group(group_);
  labels_ = device.kernel("em_labels.cl", "em_labels", "-DVF_K=" + std::to_string(K));

  p.row = static_cast<vf_int>(d.box_dims[0]);
  p.rows = static_cast<vf_int>(rows_);
  p.guard = static_cast<vf_int>(guard_);
  p.plane = static_cast<vf_int>(plane_);
  p.strength = static_cast<float>(nb.strength);
  p.neighbours = static_cast<vf_int>(stencil.offset.size());
  cl_guard("initialising EM buffers", [&] {
    auto& q = device.queue();
    // Posteriors outside the mask stay 0 in both sets: the kernel writes r * mask. Planes an
    // earlier stage cleared still are (the first E-step of a stage reads no posteriors).
    const int zeroed = planes_->post_zeroed;
    if (zeroed < K)
      for (auto& b : post_)
        q.enqueueFillBuffer(b, 0.0f, plane_ * zeroed * 4, plane_ * (K - zeroed) * 4);
    planes_->post_zeroed = std::max(zeroed, K);
    q.enqueueWriteBuffer(params_, CL_TRUE, 0, sizeof p, &p);
  });
}

void DeviceEm::set_group(size_t group) {
  const int columns = K_ * stats_per_class(d_.n, cov_) + 1;
  group_ = group;
  groups_ = (rows_ + group_ - 1) / group_;
  partial_ = device_.buffer(CL_MEM_WRITE_ONLY, groups_ * columns * 4, "EM statistics partials");
  const std::string opt = estep_options_ + " -DVF_GROUP=" + std::to_string(group_);
  estep_plain_ = device_.kernel("em_estep.cl", "em_estep", opt + " -DVF_WEIGHTING=0");
  if (!weighted_options_.empty())
    estep_weighted_ = device_.kernel("em_estep.cl", "em_estep", opt + weighted_options_);
}

double DeviceEm::estep(const Model& m, bool use_neighbours) {
  if (m.K != K_ || m.outlier != outlier_ || static_cast<int>(m.mix.size()) != mixes_)
    throw Error("classify: internal: model has " + std::to_string(m.K) + " classes");
  return estep(device_classes(m, cov_), use_neighbours);
}

double DeviceEm::estep(const std::vector<EmClass>& cls, bool use_neighbours) {
  if (static_cast<int>(cls.size()) != K_)
    throw Error("classify: internal: " + std::to_string(cls.size()) + " device classes");
  const bool weighted = use_neighbours && nb_.weighting != Weighting::None;
  const int n = d_.n, S = stats_per_class(n, cov_), columns = K_ * S + 1;
  std::vector<float> part;
  cl_guard("running the E-step and M-step statistics (kernel em_estep)", [&] {
    auto& q = device_.queue();
    q.enqueueWriteBuffer(classes_, CL_FALSE, 0, sizeof(EmClass) * K_, cls.data());
    // The group size is compiled into the kernel: a refused one rebuilds it smaller.
    device_.launch_adaptive(group_, "kernel em_estep", [&](size_t g) {
      if (g != group_) set_group(g);
      cl::Kernel& k = weighted ? estep_weighted_ : estep_plain_;
      k.setArg(0, planes_->x);
      k.setArg(1, planes_->mask);
      k.setArg(2, planes_->span);
      k.setArg(3, post_[current_]);
      k.setArg(4, post_[1 - current_]);
      k.setArg(5, classes_);
      k.setArg(6, params_);
      k.setArg(7, partial_);
      q.enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(groups_ * group_), cl::NDRange(group_));
    });
    part.resize(groups_ * columns);
    q.enqueueReadBuffer(partial_, CL_TRUE, 0, part.size() * 4, part.data());
  });
  current_ = 1 - current_;
  // Work-group partials are added on the host in double.
  std::vector<double> sum(columns, 0.0);
  for (size_t g = 0; g < groups_; ++g)
    for (int j = 0; j < columns; ++j) sum[j] += part[g * columns + j];
  Stats st(n, K_);
  for (int c = 0; c < K_; ++c) {
    const double* a = &sum[static_cast<size_t>(c) * S];
    st.r[c] = a[0];
    for (int j = 0; j < n; ++j) st.rx[c * n + j] = a[1 + j];
    int t = 1 + n;
    for (int r = 0; r < n; ++r) {
      if (cov_ == Covariance::Diagonal) {
        st.rxx[(c * n + r) * n + r] = a[t++];
        continue;
      }
      for (int j = 0; j <= r; ++j, ++t)
        st.rxx[(c * n + r) * n + j] = st.rxx[(c * n + j) * n + r] = a[t];
    }
  }
  stats_last_ = st;
  return sum[columns - 1];
}

Stats DeviceEm::statistics() {
  return stats_last_;
}

void DeviceEm::labels_kernel(float scale, cl::Buffer& labels, cl::Buffer& quantised) {
  const size_t N = static_cast<size_t>(d_.voxels);
  labels_.setArg(0, planes_->voxel);
  labels_.setArg(1, post_[current_]);
  labels_.setArg(2, static_cast<cl_int>(N));
  labels_.setArg(3, static_cast<cl_int>(plane_));
  labels_.setArg(4, static_cast<cl_int>(guard_));
  labels_.setArg(5, scale);
  labels_.setArg(6, labels);
  labels_.setArg(7, quantised);
  device_.launch(labels_, cl::NDRange(N), cl::NullRange, "kernel em_labels");
}

void DeviceEm::results(std::vector<float>* post, std::vector<uint8_t>* labels) {
  const size_t N = static_cast<size_t>(d_.voxels);
  labels->resize(N);
  cl_guard("computing labels (kernel em_labels)", [&] {
    cl::Buffer lab = device_.buffer(CL_MEM_WRITE_ONLY, N, "EM labels");
    cl::Buffer unused = device_.buffer(CL_MEM_WRITE_ONLY, 16, "EM quantised (unused)");
    labels_kernel(0.0f, lab, unused);
    device_.queue().enqueueReadBuffer(lab, CL_TRUE, 0, N, labels->data());
  });
  posteriors(post);
}

void DeviceEm::posteriors(std::vector<float>* post) {
  const size_t N = static_cast<size_t>(d_.voxels);
  post->resize(N * K_);
  cl_guard("reading the posteriors", [&] {
    auto& q = device_.queue();
    // The posterior planes mapped, not copied: on a CPU device the mapping is the buffer's
    // own memory, so the gather reads it in place.
    const size_t bytes = plane_ * K_ * 4;
    const auto* planes = static_cast<const float*>(
        q.enqueueMapBuffer(post_[current_], CL_TRUE, CL_MAP_READ, 0, bytes));
    parallel_slabs(static_cast<int64_t>(N), [&](int64_t v0, int64_t v1) {
      for (int64_t v = v0; v < v1; ++v)
        for (int k = 0; k < K_; ++k)
          (*post)[v * K_ + k] = planes[k * plane_ + guard_ + d_.box_index[v]];
    });
    q.enqueueUnmapMemObject(post_[current_], const_cast<float*>(planes));
    q.finish();
  });
}

std::vector<uint16_t> DeviceEm::quantised(float scale) {
  const size_t N = static_cast<size_t>(d_.voxels);
  std::vector<uint16_t> q16(N * K_);
  cl_guard("quantising posteriors (kernel em_labels)", [&] {
    cl::Buffer lab = device_.buffer(CL_MEM_WRITE_ONLY, N, "EM labels");
    cl::Buffer qb = device_.buffer(CL_MEM_WRITE_ONLY, q16.size() * 2, "EM quantised posteriors");
    labels_kernel(scale, lab, qb);
    device_.queue().enqueueReadBuffer(qb, CL_TRUE, 0, q16.size() * 2, q16.data());
  });
  return q16;
}

}  // namespace voxfuse::em
