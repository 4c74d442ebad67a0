#include "host/nuplan/gpkg_geometry.h"

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "host/nuplan/sqlite.h"

namespace hoplan::nuplan::gpkg {

using scene::Point;

namespace {

class WkbReader {
 public:
  WkbReader(const unsigned char* p, size_t n, const std::string& where) : p_(p), n_(n), where_(where) {}
  Geometry geometry() {
    Geometry g;
    read_one(g, true);
    return g;
  }

 private:
  [[noreturn]] void bad(const std::string& why) const { throw DataError(where_ + ": bad WKB geometry: " + why); }
  void need(size_t k) const {
    if (pos_ + k > n_) bad("truncated");
  }
  // The next value of T in the geometry's byte order.
  template <class T>
  T read() {
    need(sizeof(T));
    unsigned char b[sizeof(T)];
    std::memcpy(b, p_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    if (!little_) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  std::uint32_t u32() { return read<std::uint32_t>(); }
  double f64() { return read<double>(); }
  void read_one(Geometry& g, bool top) {
    need(1);
    little_ = p_[pos_++] == 1;
    std::uint32_t type = u32();
    int dims = 2;
    if (type & 0x80000000u) dims += 1;  // EWKB Z
    if (type & 0x40000000u) dims += 1;  // EWKB M
    type &= 0x0fffffffu;
    if (type >= 3000) dims = 4, type -= 3000;
    else if (type >= 2000) dims = 3, type -= 2000;
    else if (type >= 1000) dims = 3, type -= 1000;
    auto point = [&]() {
      Point q{f64(), f64()};
      for (int d = 2; d < dims; ++d) f64();
      return q;
    };
    auto ring = [&]() {
      const std::uint32_t k = u32();
      if (k > n_) bad("point count too large");
      std::vector<Point> r(k);
      for (auto& q : r) q = point();
      return r;
    };
    switch (type) {
      case 1: g.rings.push_back({point()}); break;
      case 2: g.rings.push_back(ring()); break;
      case 3: {
        const std::uint32_t nr = u32();
        for (std::uint32_t i = 0; i < nr; ++i) g.rings.push_back(ring());
        break;
      }
      case 4:
      case 5:
      case 6: {
        if (!top) bad("nested multi-geometry");
        const std::uint32_t k = u32();
        // A multi-polygon keeps only its first (largest in nuPlan's maps) polygon's rings.
        for (std::uint32_t i = 0; i < k; ++i) {
          Geometry part;
          read_one(part, false);
          if (i == 0) g = std::move(part);
        }
        break;
      }
      default: bad("unsupported type " + std::to_string(type));
    }
  }
  const unsigned char* p_;
  size_t n_;
  size_t pos_ = 0;
  bool little_ = true;
  std::string where_;
};

}  // namespace

// GeoPackage binary: 'GP', version, flags, srs_id, envelope, then WKB.
Geometry parse_blob(const std::vector<unsigned char>& b, const std::string& where) {
  if (b.size() < 8 || b[0] != 'G' || b[1] != 'P') throw DataError(where + ": geometry is not a GeoPackage blob");
  const int flags = b[3];
  const int envelope = (flags >> 1) & 7;
  static const int env_doubles[] = {0, 4, 6, 6, 8};
  if (envelope > 4) throw DataError(where + ": bad GeoPackage envelope code");
  if (flags & 0x10) return {};  // empty geometry
  const size_t offset = 8 + 8 * static_cast<size_t>(env_doubles[envelope]);
  if (b.size() < offset) throw DataError(where + ": truncated GeoPackage header");
  return WkbReader(b.data() + offset, b.size() - offset, where).geometry();
}

namespace {

void put_u32(std::vector<unsigned char>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
void put_f64(std::vector<unsigned char>& b, double d) {
  std::uint64_t v;
  std::memcpy(&v, &d, 8);
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

}  // namespace

std::vector<unsigned char> make_blob(int kind, const std::vector<Point>& pts) {
  std::vector<unsigned char> b{'G', 'P', 0, 0x03};  // version 0, little endian, xy envelope
  put_u32(b, 4326);
  scene::Aabb box = scene::bounds(pts);
  put_f64(b, box.x0), put_f64(b, box.x1), put_f64(b, box.y0), put_f64(b, box.y1);
  b.push_back(1);
  put_u32(b, static_cast<std::uint32_t>(kind));
  if (kind == 1) {
    put_f64(b, pts[0].x), put_f64(b, pts[0].y);
  } else if (kind == 2) {
    put_u32(b, static_cast<std::uint32_t>(pts.size()));
    for (const Point& p : pts) put_f64(b, p.x), put_f64(b, p.y);
  } else {
    put_u32(b, 1);
    put_u32(b, static_cast<std::uint32_t>(pts.size() + 1));  // closed ring
    for (const Point& p : pts) put_f64(b, p.x), put_f64(b, p.y);
    put_f64(b, pts[0].x), put_f64(b, pts[0].y);
  }
  return b;
}

}  // namespace hoplan::nuplan::gpkg
