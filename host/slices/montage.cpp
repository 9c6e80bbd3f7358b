// Montages of slice pictures and a legend row (text through OpenImageIO, io/image_module.hpp,
// when a font exists).

#include <algorithm>
#include <filesystem>

#include "io/image_module.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/slices.hpp"

namespace voxfuse {
namespace {

constexpr float kBackground[4] = {0.08f, 0.08f, 0.08f, 1.0f};

Image blank(int w, int h) {
  Image img;
  img.width = w;
  img.height = h;
  img.rgba.resize(static_cast<size_t>(w) * h * 4);
  for (size_t i = 0; i < img.rgba.size(); ++i) img.rgba[i] = kBackground[i % 4];
  return img;
}

void blit(Image& dst, const Image& src, int x0, int y0) {
  for (int y = 0; y < src.height; ++y)
    for (int x = 0; x < src.width; ++x) {
      const int dx = x0 + x, dy = y0 + y;
      if (dx < 0 || dy < 0 || dx >= dst.width || dy >= dst.height) continue;
      std::copy_n(&src.rgba[(static_cast<size_t>(y) * src.width + x) * 4], 4,
                  &dst.rgba[(static_cast<size_t>(dy) * dst.width + dx) * 4]);
    }
}

// A font for labels: DejaVu Sans from fonts-dejavu-core (none: the legend has no text).
std::string font_path() {
  const char* candidates[] = {"/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                              "/usr/share/fonts/TTF/DejaVuSans.ttf"};
  for (const char* c : candidates)
    if (std::filesystem::exists(c)) return c;
  return "";
}

}  // namespace

Image tile_images(const std::vector<Image>& tiles, int columns, int gap) {
  if (tiles.empty()) return blank(1, 1);
  columns = std::max(1, std::min<int>(columns, static_cast<int>(tiles.size())));
  const int rows = (static_cast<int>(tiles.size()) + columns - 1) / columns;
  std::vector<int> col_w(columns, 0), row_h(rows, 0);
  for (size_t i = 0; i < tiles.size(); ++i) {
    col_w[i % columns] = std::max(col_w[i % columns], tiles[i].width);
    row_h[i / columns] = std::max(row_h[i / columns], tiles[i].height);
  }
  int W = gap, H = gap;
  for (int w : col_w) W += w + gap;
  for (int h : row_h) H += h + gap;
  Image out = blank(W, H);
  int y = gap;
  for (int r = 0; r < rows; ++r) {
    int x = gap;
    for (int c = 0; c < columns; ++c) {
      const size_t i = static_cast<size_t>(r) * columns + c;
      if (i < tiles.size()) blit(out, tiles[i], x, y + (row_h[r] - tiles[i].height) / 2);
      x += col_w[c] + gap;
    }
    y += row_h[r] + gap;
  }
  return out;
}

Image add_legend(const Image& image, const std::vector<std::string>& labels,
                 const std::vector<std::array<float, 3>>& colours) {
  const int row = 28, swatch = 16, entry_w = 150;
  const int per_row = std::max(1, image.width / entry_w);
  const int rows = (static_cast<int>(labels.size()) + per_row - 1) / per_row;
  Image out = blank(image.width, image.height + rows * row + 4);
  blit(out, image, 0, 0);
  // Swatches are drawn by hand so the legend exists even without a font.
  for (size_t i = 0; i < labels.size() && i < colours.size(); ++i) {
    const int x0 = 8 + static_cast<int>(i % per_row) * entry_w;
    const int y0 = image.height + 6 + static_cast<int>(i / per_row) * row;
    Image sw = blank(swatch, swatch);
    for (int p = 0; p < swatch * swatch; ++p)
      for (int c = 0; c < 3; ++c) sw.rgba[p * 4 + c] = colours[i][c];
    blit(out, sw, x0, y0);
  }
  const std::string font = font_path();
  if (font.empty()) return out;
  const image_module::Api& images = image_module::api();
  const float white[4] = {0.95f, 0.95f, 0.95f, 1.0f};
  for (size_t i = 0; i < labels.size(); ++i) {
    const int x0 = 8 + static_cast<int>(i % per_row) * entry_w + swatch + 6;
    const int y0 = image.height + 6 + static_cast<int>(i / per_row) * row + swatch - 2;
    if (!images.draw_text(out.rgba.data(), out.width, out.height, x0, y0, labels[i], 15, font,
                          white))
      break;
  }
  return out;
}

}  // namespace voxfuse
