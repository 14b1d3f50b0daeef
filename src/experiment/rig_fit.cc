// keepout fit's statistics (rig_fit.h): a rig's robots measured from session records
#include "keepout/rig_fit.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

#include <fmt/format.h>

#include "keepout/config.h"
#include "keepout/learn.h"

namespace keepout {

namespace {

constexpr double kTopQuantile = 0.99;

// one log's decisions into tracks, a record at a time: (trial, robot) -> its track
class TrackBuilder {
 public:
  TrackBuilder(SessionTracks& out, std::vector<double>& gaps) : out_(out), gaps_(gaps) {}
  void add(const DecisionRecord& d) {
    if (auto it = last_t_.find(d.trial); it != last_t_.end()) {
      if (d.t <= it->second) throw std::invalid_argument(fmt::format("t: {} does not follow {}", d.t, it->second));
      gaps_.push_back(d.t - it->second);
    }
    last_t_[d.trial] = d.t;
    for (std::size_t i = 0; i < d.robots.size(); ++i) {
      auto [it, fresh] = of_.try_emplace({d.trial, i}, out_.tracks.size());
      if (fresh) out_.tracks.push_back({d.robots[i].role, {}, {}});
      RobotTrack& tr = out_.tracks[it->second];
      tr.samples.push_back(d.robots[i]);
      tr.t.push_back(d.t);
    }
  }

 private:
  SessionTracks& out_;
  std::vector<double>& gaps_;
  std::map<std::pair<std::int64_t, std::size_t>, std::size_t> of_;
  std::map<std::int64_t, double> last_t_;
};

}  // namespace

void add_session_records(const std::vector<DecisionRecord>& log, SessionTracks& out, std::vector<double>& gaps) {
  TrackBuilder b(out, gaps);
  for (const DecisionRecord& d : log) b.add(d);
}

SessionTracks read_session_tracks(const std::vector<std::string>& paths) {
  SessionTracks out;
  std::vector<double> gaps;
  for (const std::string& path : paths) {
    TrackBuilder b(out, gaps);
    for (const SessionLine& l : read_session_log(path)) {
      if (l.kind != SessionLine::Kind::kDecision) continue;
      try {
        b.add(l.decision);
      } catch (const std::invalid_argument& e) {
        throw ConfigError(fmt::format("{}:{}: {}", path, l.line, e.what()));
      }
    }
  }
  if (gaps.empty()) throw ConfigError("keepout fit: the logs hold no two decisions of one trial: nothing to fit");
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
  out.period = gaps[gaps.size() / 2];
  return out;
}

namespace {

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto k = static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// what one role's tracks show; each a list of per-decision measurements
struct Measures {
  std::vector<double> speed;      // |p(k+1) - p(k)| / dt, in play
  std::vector<double> accel;      // |p(k+2) - 2 p(k) + p(k-2)| / (2 dt)^2, in play
  std::vector<Vec2> vel_error;    // v(k) - (p(k+1) - p(k-1)) / 2dt
  std::vector<Vec2> vel_accel;    // the acceleration (p(k+1) - 2 p(k) + p(k-1)) / dt^2 there
  std::vector<double> behind;     // the reference's lead along the motion, mm
  std::vector<double> moving;     // the speed at those decisions
  std::vector<double> still_pos;  // an impeded robot's position's spread about its mean, squared
  std::vector<double> turn;       // |h(k+1) - h(k)| / dt, wrapped, in play
};

Measures measure(const std::vector<const RobotTrack*>& tracks) {
  Measures m;
  for (const RobotTrack* tr : tracks) {
    const auto& s = tr->samples;
    const auto& t = tr->t;
    for (std::size_t k = 0; k + 1 < s.size(); ++k) {
      const double dt = t[k + 1] - t[k];
      if (s[k].impeded || s[k + 1].impeded) continue;
      m.speed.push_back(distance(s[k + 1].pos, s[k].pos) / dt);
      if (s[k].heading && s[k + 1].heading)
        m.turn.push_back(std::abs(wrap_angle(*s[k + 1].heading - *s[k].heading)) / dt);
      if (k == 0) continue;
      // over two decision periods each side: the positions' noise weighs a
      // quarter of what it would over one
      if (k >= 2 && k + 2 < s.size() && !s[k - 2].impeded && !s[k - 1].impeded && !s[k + 2].impeded) {
        const double before = t[k] - t[k - 2], after = t[k + 2] - t[k];
        if (std::abs(after - before) <= 0.25 * after)
          m.accel.push_back(norm(s[k + 2].pos - s[k].pos * 2.0 + s[k - 2].pos) / (before * after));
      }
      const double dt0 = t[k] - t[k - 1];
      if (s[k - 1].impeded || std::abs(dt - dt0) > 0.5 * dt) continue;
      const Vec2 fd = (s[k + 1].pos - s[k - 1].pos) * (1.0 / (dt + dt0));
      m.vel_error.push_back(s[k].vel - fd);
      m.vel_accel.push_back((s[k + 1].pos - s[k].pos * 2.0 + s[k - 1].pos) * (1.0 / (dt * dt0)));
      const double v = norm(fd);
      if (s[k].ref && v > 100.0) {
        m.behind.push_back(dot(*s[k].ref - s[k].pos, fd * (1.0 / v)));
        m.moving.push_back(v);
      }
    }
  }
  return m;
}

// the central difference's own error, from the positions' (a few mm over two
// decision periods: small beside a tracker's velocity error) is not taken
// off: the estimate is an upper bound by a few mm/s
double velocity_noise(const Measures& m) {
  if (m.vel_error.empty()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (const Vec2& e : m.vel_error) sum += norm2(e);
  return std::sqrt(sum / static_cast<double>(m.vel_error.size()));
}

// the tracked velocity's error as a lag behind the robot's: e = -lag a (least
// squares over every component, a a central-difference acceleration), and
// the RMS of what the lag leaves (the rest, a white error)
struct VelocityLag {
  double lag = std::numeric_limits<double>::quiet_NaN(), rest = std::numeric_limits<double>::quiet_NaN();
};
VelocityLag velocity_lag(const Measures& m) {
  double aa = 0, ae = 0;
  for (std::size_t i = 0; i < m.vel_error.size(); ++i) {
    aa += dot(m.vel_accel[i], m.vel_accel[i]);
    ae += dot(m.vel_accel[i], m.vel_error[i]);
  }
  if (m.vel_error.empty() || !(aa > 0)) return {};
  VelocityLag l;
  l.lag = -ae / aa;
  double rest = 0;
  for (std::size_t i = 0; i < m.vel_error.size(); ++i) rest += norm2(m.vel_error[i] + m.vel_accel[i] * l.lag);
  l.rest = std::sqrt(rest / static_cast<double>(m.vel_error.size()));
  return l;
}

void pool(Measures& into, const Measures& m) {
  into.vel_error.insert(into.vel_error.end(), m.vel_error.begin(), m.vel_error.end());
  into.vel_accel.insert(into.vel_accel.end(), m.vel_accel.begin(), m.vel_accel.end());
}

double lag_s(const Measures& m) {
  if (m.behind.empty()) return std::numeric_limits<double>::quiet_NaN();
  double b = 0, v = 0;
  for (std::size_t i = 0; i < m.behind.size(); ++i) {
    b += m.behind[i];
    v += m.moving[i];
  }
  return b / v;
}

}  // namespace

RigFit fit_rig(const SessionTracks& in) {
  const std::vector<RobotTrack>& tracks = in.tracks;
  RigFit f;
  f.period = in.period;
  f.robot_tracks = tracks.size();
  // the point estimates, then their 95% intervals from resampling the tracks
  auto estimate = [&](const std::vector<const RobotTrack*>& sel, int r, RigFit& out) {
    const Measures m = measure(sel);
    out.role[r].speed.value = quantile(m.speed, kTopQuantile);
    out.role[r].accel.value = quantile(m.accel, kTopQuantile);
    out.role[r].lag.value = lag_s(m);
    out.role[r].turn.value = quantile(m.turn, kTopQuantile);
    out.role[r].decisions = m.speed.size();
    return m;
  };
  std::vector<const RobotTrack*> by_role[2];
  for (const RobotTrack& t : tracks) by_role[static_cast<int>(t.role)].push_back(&t);
  Measures all;
  for (int r = 0; r < 2; ++r) {
    pool(all, estimate(by_role[r], r, f));
  }
  f.velocity_noise.value = velocity_noise(all);
  const VelocityLag vl = velocity_lag(all);
  f.velocity_lag.value = vl.lag;
  f.velocity_rest.value = vl.rest;
  std::vector<double> lags, rests;
  Rng rng(1);
  std::vector<double> boot[2][4], noise;
  for (int b = 0; b < kFitResamples; ++b) {
    RigFit g;
    Measures pooled;
    for (int r = 0; r < 2; ++r) {
      if (by_role[r].empty()) continue;
      std::vector<const RobotTrack*> pick;
      for (std::size_t i = 0; i < by_role[r].size(); ++i)
        pick.push_back(by_role[r][rng.below(static_cast<std::uint32_t>(by_role[r].size()))]);
      pool(pooled, estimate(pick, r, g));
      boot[r][0].push_back(g.role[r].speed.value);
      boot[r][1].push_back(g.role[r].accel.value);
      boot[r][2].push_back(g.role[r].lag.value);
      boot[r][3].push_back(g.role[r].turn.value);
    }
    noise.push_back(velocity_noise(pooled));
    const VelocityLag l = velocity_lag(pooled);
    lags.push_back(l.lag);
    rests.push_back(l.rest);
  }
  auto interval = [](FitEstimate& e, std::vector<double> v) {
    std::erase_if(v, [](double x) { return !std::isfinite(x); });
    if (v.empty()) return;
    e.lo = quantile(v, 0.025);
    e.hi = quantile(v, 0.975);
  };
  for (int r = 0; r < 2; ++r) {
    interval(f.role[r].speed, boot[r][0]);
    interval(f.role[r].accel, boot[r][1]);
    interval(f.role[r].lag, boot[r][2]);
    interval(f.role[r].turn, boot[r][3]);
  }
  interval(f.velocity_noise, noise);
  interval(f.velocity_lag, lags);
  interval(f.velocity_rest, rests);
  return f;
}


}  // namespace keepout
