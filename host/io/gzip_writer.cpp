// write_bytes: a file's bytes, plain or as gzip, with every write checked. Compression runs
// through libdeflate (several times faster than zlib at the same level and ratio) on chunks of
// 8 MiB, each its own gzip member, compressed on every core and written in order: a file of
// concatenated members is one valid gzip stream (RFC 1952), which zlib's gzread, nibabel,
// ITK and FSL read as such.
#include <libdeflate.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <thread>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::io_detail {

namespace {

constexpr size_t kChunk = size_t(8) << 20;

struct CompressorDeleter {
  void operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
};

// The bytes [begin, end) of the logical stream that `parts` form, copied into out.
void gather(const std::vector<ByteSpan>& parts, size_t begin, size_t end,
            std::vector<uint8_t>* out) {
  out->resize(end - begin);
  size_t at = 0, pos = 0;
  for (const auto& p : parts) {
    const size_t lo = std::max(begin, pos), hi = std::min(end, pos + p.size);
    if (lo < hi) std::memcpy(out->data() + at, p.data + (lo - pos), hi - lo), at += hi - lo;
    pos += p.size;
  }
}

}  // namespace

void write_bytes(const std::string& path, const std::string& file,
                 const std::vector<ByteSpan>& parts, int level) {
  FILE* f = std::fopen(file.c_str(), "wb");
  if (!f) throw Error(path + ": cannot create " + file + ": " + std::strerror(errno));
  std::unique_ptr<FILE, int (*)(FILE*)> closer(f, &std::fclose);
  auto put = [&](const void* data, size_t n) {
    if (n > 0 && std::fwrite(data, 1, n, f) != n)
      throw Error(path + ": write failed: " + std::strerror(errno));
  };
  if (level < 0) {
    for (const auto& p : parts) put(p.data, p.size);
  } else {
    size_t total = 0;
    for (const auto& p : parts) total += p.size;
    const size_t chunks = std::max<size_t>(1, (total + kChunk - 1) / kChunk);
    const size_t workers =
        std::min<size_t>(chunks, std::max(1u, std::min(8u, std::thread::hardware_concurrency())));
    // Batches of `workers` chunks: each thread compresses one, then they are written in order.
    std::vector<std::vector<uint8_t>> in(workers), out(workers);
    std::vector<size_t> sizes(workers);
    std::vector<std::unique_ptr<libdeflate_compressor, CompressorDeleter>> comp;
    for (size_t w = 0; w < workers; ++w) {
      comp.emplace_back(libdeflate_alloc_compressor(level));
      if (!comp.back()) throw Error(path + ": cannot allocate a compressor");
    }
    for (size_t first = 0; first < chunks; first += workers) {
      const size_t n = std::min(workers, chunks - first);
      auto work = [&](size_t w) {
        const size_t begin = (first + w) * kChunk, end = std::min(total, begin + kChunk);
        gather(parts, begin, end, &in[w]);
        out[w].resize(libdeflate_gzip_compress_bound(comp[w].get(), in[w].size()));
        sizes[w] = libdeflate_gzip_compress(comp[w].get(), in[w].data(), in[w].size(),
                                            out[w].data(), out[w].size());
      };
      std::vector<std::thread> threads;
      for (size_t w = 1; w < n; ++w) threads.emplace_back(work, w);
      work(0);
      for (auto& t : threads) t.join();
      for (size_t w = 0; w < n; ++w) {
        if (sizes[w] == 0) throw Error(path + ": compression failed");
        put(out[w].data(), sizes[w]);
      }
    }
  }
  if (std::fflush(f) != 0) throw Error(path + ": write failed: " + std::strerror(errno));
  closer.release();
  if (std::fclose(f) != 0) throw Error(path + ": write failed when closing the file");
}

}  // namespace voxfuse::io_detail
