#include <ft2build.h>
#include FT_FREETYPE_H
#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/files.h"
#include "keepout/render.h"

namespace keepout {

Canvas::Canvas(int width, int height) : w_(width), h_(height) {
  if (width < 1 || height < 1 || width > 16384 || height > 16384)
    throw std::invalid_argument(fmt::format("Canvas: {} x {} pixels is not a drawable size", width, height));
  px_.assign(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4, 0);
}

Rgba Canvas::at(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x)) * 4;
  return {px_[i], px_[i + 1], px_[i + 2], px_[i + 3]};
}

void Canvas::clear(Rgba c) {
  for (std::size_t i = 0; i < px_.size(); i += 4) {
    px_[i] = c.r;
    px_[i + 1] = c.g;
    px_[i + 2] = c.b;
    px_[i + 3] = c.a;
  }
}

void Canvas::blend(int x, int y, Rgba c, double coverage) {
  if (x < 0 || y < 0 || x >= w_ || y >= h_ || coverage <= 0.0) return;
  const double a = std::min(1.0, coverage) * (c.a / 255.0);
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x)) * 4;
  auto mix = [a](std::uint8_t dst, std::uint8_t src) {
    return static_cast<std::uint8_t>(std::lround(dst + (src - dst) * a));
  };
  px_[i] = mix(px_[i], c.r);
  px_[i + 1] = mix(px_[i + 1], c.g);
  px_[i + 2] = mix(px_[i + 2], c.b);
  px_[i + 3] = 255;
}

void Canvas::fill_rect(int x, int y, int w, int h, Rgba c) {
  for (int j = std::max(0, y); j < std::min(h_, y + h); ++j)
    for (int i = std::max(0, x); i < std::min(w_, x + w); ++i) blend(i, j, c);
}

namespace {

// pixel centres at (i + 0.5, j + 0.5); coverage from the signed distance to the shape's edge
template <class Coverage>
void shade(Canvas& cv, double x0, double y0, double x1, double y1, Rgba c, Coverage&& cov) {
  const int i0 = std::max(0, static_cast<int>(std::floor(x0))), i1 = std::min(cv.width() - 1, static_cast<int>(std::ceil(x1)));
  const int j0 = std::max(0, static_cast<int>(std::floor(y0))), j1 = std::min(cv.height() - 1, static_cast<int>(std::ceil(y1)));
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) cv.blend(i, j, c, std::clamp(cov(i + 0.5, j + 0.5), 0.0, 1.0));
}

}  // namespace

void Canvas::fill_circle(double cx, double cy, double r, Rgba c) {
  shade(*this, cx - r - 1, cy - r - 1, cx + r + 1, cy + r + 1, c,
        [&](double x, double y) { return r - std::hypot(x - cx, y - cy) + 0.5; });
}

void Canvas::ring(double cx, double cy, double r, double t, Rgba c) {
  shade(*this, cx - r - t, cy - r - t, cx + r + t, cy + r + t, c,
        [&](double x, double y) { return t / 2 - std::abs(std::hypot(x - cx, y - cy) - r) + 0.5; });
}

void Canvas::line(double x0, double y0, double x1, double y1, double t, Rgba c) {
  const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
  shade(*this, std::min(x0, x1) - t, std::min(y0, y1) - t, std::max(x0, x1) + t, std::max(y0, y1) + t, c,
        [&](double x, double y) {
          const double s = len2 > 0 ? std::clamp(((x - x0) * dx + (y - y0) * dy) / len2, 0.0, 1.0) : 0.0;
          return t / 2 - std::hypot(x - (x0 + s * dx), y - (y0 + s * dy)) + 0.5;
        });
}

namespace {

// the one font, loaded on first use; text drawing is serialised on it
struct Font {
  FT_Library lib = nullptr;
  FT_Face face = nullptr;
  std::mutex m;
  Font() {
    if (FT_Init_FreeType(&lib) != 0) return;
    for (const char* path : {"/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf",
                             "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"})
      if (FT_New_Face(lib, path, 0, &face) == 0) return;
    face = nullptr;
  }
  ~Font() {
    if (face) FT_Done_Face(face);
    if (lib) FT_Done_FreeType(lib);
  }
};

Font& font() {
  static Font f;
  return f;
}

}  // namespace

int Canvas::text(int x, int y, std::string_view s, int px, Rgba c) {
  Font& f = font();
  if (f.face == nullptr) return 0;
  std::lock_guard lock(f.m);
  FT_Set_Pixel_Sizes(f.face, 0, static_cast<FT_UInt>(px));
  int pen = x;
  for (unsigned char ch : s) {
    if (FT_Load_Char(f.face, ch, FT_LOAD_RENDER) != 0) continue;
    const FT_GlyphSlot g = f.face->glyph;
    for (unsigned row = 0; row < g->bitmap.rows; ++row)
      for (unsigned col = 0; col < g->bitmap.width; ++col) {
        const unsigned char v = g->bitmap.buffer[row * static_cast<unsigned>(g->bitmap.pitch) + col];
        if (v) blend(pen + g->bitmap_left + static_cast<int>(col), y - g->bitmap_top + static_cast<int>(row), c, v / 255.0);
      }
    pen += static_cast<int>(g->advance.x >> 6);
  }
  return pen - x;
}

void write_png(const Canvas& canvas, const std::string& path) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(canvas.width());
  image.height = static_cast<png_uint_32>(canvas.height());
  image.format = PNG_FORMAT_RGBA;
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&image, nullptr, &size, 0, canvas.pixels().data(), 0, nullptr))
    throw std::runtime_error(fmt::format("{}: PNG encoding failed: {}", path, image.message));
  std::string bytes(size, '\0');
  if (!png_image_write_to_memory(&image, bytes.data(), &size, 0, canvas.pixels().data(), 0, nullptr))
    throw std::runtime_error(fmt::format("{}: PNG encoding failed: {}", path, image.message));
  AtomicFile f(path);
  f.stream().write(bytes.data(), static_cast<std::streamsize>(size));
  f.commit();
}

}  // namespace keepout
