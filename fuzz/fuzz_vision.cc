// libFuzzer: a sequence of datagrams on the SSL rig's vision port, read as
// the rig reads them (parse_vision, the geometry packet's field, then
// ssl::VisionGate) at wall-clock times the input also gives. The input is a
// list of records: a kind byte, a wall-clock step (u16, ms), then for kind 0
// a raw datagram (u16 length, bytes) and for kind 1 a detection frame built
// from fields (camera u8, t_capture f64, robots u8, each team-id u8, x, y,
// orientation f32) and serialized, so that the gate is reached with any
// times and positions. The session's invariants, after every datagram: its
// clock finite, never going back, never ahead of the wall time (times the
// time scale) by more than max_jump_s and 1% of the time; every robot of a
// frame it may act on finite and on the field (or, before geometry, within
// 20 m).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>

#include "keepout/ssl.h"

namespace {

struct Reader {
  const std::uint8_t* p;
  std::size_t n;
  template <class T>
  bool get(T& out) {
    if (n < sizeof(T)) return false;
    std::memcpy(&out, p, sizeof(T));
    p += sizeof(T);
    n -= sizeof(T);
    return true;
  }
};

[[noreturn]] void broken(const char* what, double a, double b) {
  std::fprintf(stderr, "invariant broken: %s (%g, %g)\n", what, a, b);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace keepout::ssl;
  Reader in{data, size};
  VisionGateConfig c;
  std::uint8_t scale = 0;
  if (in.get(scale)) c.time_scale = 1 + scale % 16;  // 1..16, as the simulated world's time_scale may be
  VisionGate gate(c);
  std::optional<FieldSize> field;
  double wall = 0.0, clock = 0.0;
  for (int records = 0; records < 4096; ++records) {
    std::uint8_t kind = 0;
    std::uint16_t step_ms = 0;
    if (!in.get(kind) || !in.get(step_ms)) break;
    wall += step_ms / 1000.0;
    std::string datagram;
    if (kind % 2 == 0) {
      std::uint16_t len = 0;
      if (!in.get(len)) break;
      len = static_cast<std::uint16_t>(std::min<std::size_t>(len, in.n));
      datagram.assign(reinterpret_cast<const char*>(in.p), len);
      in.p += len;
      in.n -= len;
    } else {
      VisionPacket p;
      DetectionFrame f;
      std::uint8_t camera = 0, robots = 0;
      if (!in.get(camera) || !in.get(f.t_capture) || !in.get(robots)) break;
      f.camera_id = camera;
      for (int r = 0; r < robots % 16; ++r) {
        std::uint8_t who = 0;
        float x = 0, y = 0, o = 0;
        if (!in.get(who) || !in.get(x) || !in.get(y) || !in.get(o)) break;
        f.robots.push_back({who & 0x80 ? Team::kBlue : Team::kYellow, who & 0x0F, {x, y}, o, 1.0});
      }
      p.detection = f;
      if (kind & 0x80) p.field = FieldSize{9000, 6000, 300};
      datagram = serialize(p);
    }
    VisionPacket p;
    try {
      p = parse_vision(datagram);
    } catch (const ProtocolError&) {
      continue;
    }
    // as the rig takes a geometry packet's field (SslRig::plausible)
    if (p.field && std::isfinite(p.field->length) && std::isfinite(p.field->width) && std::isfinite(p.field->boundary) &&
        p.field->length >= 1 && p.field->width >= 1 && p.field->boundary >= 0 && p.field->length <= 1e5 &&
        p.field->width <= 1e5 && p.field->boundary <= 1e5)
      field = p.field;
    if (!p.detection) continue;
    const auto t = gate.admit(*p.detection, wall, field);
    if (!t) continue;
    if (!std::isfinite(*t)) broken("the clock is not finite", *t, 0);
    if (*t < clock) broken("the clock went back", *t, clock);
    if (*t > wall * c.time_scale + c.max_jump_s + 0.011 * wall * c.time_scale + 1e-9)
      broken("the clock ran ahead of the wall time", *t, wall);
    clock = *t;
    const double hl = field ? field->length / 2 + field->boundary + c.margin_mm : 20000.0;
    const double hw = field ? field->width / 2 + field->boundary + c.margin_mm : 20000.0;
    for (const RobotSeen& r : p.detection->robots) {
      if (!std::isfinite(r.pos.x) || !std::isfinite(r.pos.y) || !std::isfinite(r.confidence) ||
          (r.orientation && !std::isfinite(*r.orientation)))
        broken("a robot not finite was used", r.pos.x, r.pos.y);
      if (std::abs(r.pos.x) > hl || std::abs(r.pos.y) > hw) broken("a robot off the field was used", r.pos.x, r.pos.y);
    }
  }
  return 0;
}
