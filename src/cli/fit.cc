// keepout fit: what a rig's robots did, measured from robot session logs
// (keepout robot --log), as the game keys that describe it
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "json_lines.h"
#include "keepout/files.h"
#include "keepout/geom.h"
#include "keepout/sim.h"

namespace keepout::cli {

namespace {

constexpr int kMaxDepth = 16;        // a decision record nests 4 deep; deeper is not a log of ours
constexpr int kBootstrap = 200;      // resamples of the trials, for the intervals
constexpr double kTopQuantile = 0.99;

struct Sample {
  double t = 0;
  Vec2 pos, vel, ref;
  double heading = 0;
  bool has_ref = false, has_heading = false, impeded = false;
};

// one robot through one trial: its decision records in order
struct Track {
  Role role = Role::kAttacker;
  std::vector<Sample> samples;
};

struct FitArgs {
  std::vector<std::string> logs;
  bool json = false;
};

// the nesting depth of a JSON text, counted before it is parsed (a line nested
// thousands deep is refused, not recursed into)
Vec2 point_of(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array() || it->size() != 2 || !(*it)[0].is_number() || !(*it)[1].is_number())
    throw std::invalid_argument(fmt::format("{}: expected [x, y], two numbers", key));
  const Vec2 v{(*it)[0].get<double>(), (*it)[1].get<double>()};
  if (!std::isfinite(v.x) || !std::isfinite(v.y)) throw std::invalid_argument(fmt::format("{}: not finite", key));
  return v;
}

// every robot's track in every trial of the logs; decision records only
// (calibration and trial lines are read for their shape and skipped)
std::vector<Track> read_logs(const std::vector<std::string>& logs, double& period) {
  std::vector<Track> tracks;
  std::vector<double> gaps;
  for (const std::string& path : logs) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(fmt::format("{}: cannot open the log", path));
    std::map<std::pair<long, std::size_t>, std::size_t> of;  // (trial, robot) -> tracks index
    std::map<long, double> last_t;
    std::string line;
    for (int n = 1; read_bounded_line(in, line, kMaxLineBytes, fmt::format("{}:{}", path, n)); ++n) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      const std::string where = fmt::format("{}:{}", path, n);
      if (json_depth(line) > kMaxDepth)
        throw ConfigError(fmt::format("{}: nested deeper than {} levels: not a line of a keepout robot log", where,
                                      kMaxDepth));
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(line);
      } catch (const nlohmann::json::exception& e) {
        throw ConfigError(fmt::format("{}: not JSON: {}", where, e.what()));
      }
      try {
        if (!j.is_object() || !j.contains("event") || !j["event"].is_string())
          throw std::invalid_argument(R"(expected an object with "event" (a line of keepout robot --log))");
        if (j["event"] != "decision") continue;
        if (!j.contains("trial") || !j["trial"].is_number_integer()) throw std::invalid_argument("trial: expected an integer");
        if (!j.contains("t") || !j["t"].is_number()) throw std::invalid_argument("t: expected a number (s)");
        if (!j.contains("robots") || !j["robots"].is_array()) throw std::invalid_argument("robots: expected an array");
        const long trial = j["trial"].get<long>();
        const double t = j["t"].get<double>();
        if (!std::isfinite(t)) throw std::invalid_argument("t: not finite");
        if (auto it = last_t.find(trial); it != last_t.end()) {
          if (t <= it->second) throw std::invalid_argument(fmt::format("t: {} does not follow {}", t, it->second));
          gaps.push_back(t - it->second);
        }
        last_t[trial] = t;
        for (std::size_t i = 0; i < j["robots"].size(); ++i) {
          const auto& r = j["robots"][i];
          if (!r.is_object()) throw std::invalid_argument(fmt::format("robots[{}]: expected an object", i));
          const auto role_it = r.find("role");
          if (role_it == r.end() || !role_it->is_string())
            throw std::invalid_argument(fmt::format("robots[{}].role: expected \"attacker\" or \"defender\" (logs "
                                                    "written before keepout fit existed have no roles)", i));
          const auto role = value_in(kRoleNames, role_it->get<std::string>());
          if (!role) throw std::invalid_argument(fmt::format("robots[{}].role: expected \"attacker\" or \"defender\"", i));
          Sample s;
          s.t = t;
          s.pos = point_of(r, "pos");
          s.vel = point_of(r, "vel");
          if (r.contains("ref")) {
            s.ref = point_of(r, "ref");
            s.has_ref = true;
          }
          if (const auto h = r.find("heading"); h != r.end()) {
            if (!h->is_number() || !std::isfinite(h->get<double>()))
              throw std::invalid_argument(fmt::format("robots[{}].heading: expected a number (rad)", i));
            s.heading = h->get<double>();
            s.has_heading = true;
          }
          s.impeded = r.value("impeded", false);
          auto [it, fresh] = of.try_emplace({trial, i}, tracks.size());
          if (fresh) tracks.push_back({*role, {}});
          tracks[it->second].samples.push_back(s);
        }
      } catch (const std::invalid_argument& e) {
        throw ConfigError(fmt::format("{}: {}", where, e.what()));
      } catch (const nlohmann::json::exception& e) {
        throw ConfigError(fmt::format("{}: {}", where, e.what()));
      }
    }
  }
  if (gaps.empty()) throw ConfigError("keepout fit: the logs hold no two decisions of one trial: nothing to fit");
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
  period = gaps[gaps.size() / 2];
  return tracks;
}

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
  std::vector<double> vel_error2; // |v(k) - (p(k+1) - p(k-1)) / 2dt|^2
  std::vector<double> behind;     // the reference's lead along the motion, mm
  std::vector<double> moving;     // the speed at those decisions
  std::vector<double> still_pos;  // an impeded robot's position's spread about its mean, squared
  std::vector<double> turn;       // |h(k+1) - h(k)| / dt, wrapped, in play
};

Measures measure(const std::vector<const Track*>& tracks) {
  Measures m;
  for (const Track* tr : tracks) {
    const auto& s = tr->samples;
    for (std::size_t k = 0; k + 1 < s.size(); ++k) {
      const double dt = s[k + 1].t - s[k].t;
      if (s[k].impeded || s[k + 1].impeded) continue;
      m.speed.push_back(distance(s[k + 1].pos, s[k].pos) / dt);
      if (s[k].has_heading && s[k + 1].has_heading)
        m.turn.push_back(std::abs(wrap_angle(s[k + 1].heading - s[k].heading)) / dt);
      if (k == 0) continue;
      // over two decision periods each side: the positions' noise weighs a
      // quarter of what it would over one
      if (k >= 2 && k + 2 < s.size() && !s[k - 2].impeded && !s[k - 1].impeded && !s[k + 2].impeded) {
        const double before = s[k].t - s[k - 2].t, after = s[k + 2].t - s[k].t;
        if (std::abs(after - before) <= 0.25 * after)
          m.accel.push_back(norm(s[k + 2].pos - s[k].pos * 2.0 + s[k - 2].pos) / (before * after));
      }
      const double dt0 = s[k].t - s[k - 1].t;
      if (s[k - 1].impeded || std::abs(dt - dt0) > 0.5 * dt) continue;
      const Vec2 fd = (s[k + 1].pos - s[k - 1].pos) * (1.0 / (dt + dt0));
      m.vel_error2.push_back(norm2(s[k].vel - fd));
      const double v = norm(fd);
      if (s[k].has_ref && v > 100.0) {
        m.behind.push_back(dot(s[k].ref - s[k].pos, fd * (1.0 / v)));
        m.moving.push_back(v);
      }
    }
  }
  return m;
}

struct Estimate {
  double value = std::numeric_limits<double>::quiet_NaN(), lo = value, hi = value;
};

struct RoleFit {
  Estimate speed, accel, lag, turn;
  std::size_t decisions = 0;
};
struct Fit {
  RoleFit role[2];
  Estimate velocity_noise;
  double period = 0;
  std::size_t trials = 0, robots_tracks = 0;
};

// the central difference's own error, from the positions' (a few mm over two
// decision periods: small beside a tracker's velocity error) is not taken
// off: the estimate is an upper bound by a few mm/s
double velocity_noise(const Measures& m) {
  if (m.vel_error2.empty()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (double e : m.vel_error2) sum += e;
  return std::sqrt(sum / static_cast<double>(m.vel_error2.size()));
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

Fit fit(const std::vector<Track>& tracks, double period) {
  Fit f;
  f.period = period;
  f.robots_tracks = tracks.size();
  // the point estimates, then their 95% intervals from resampling the tracks
  auto estimate = [&](const std::vector<const Track*>& sel, int r, Fit& out) {
    const Measures m = measure(sel);
    out.role[r].speed.value = quantile(m.speed, kTopQuantile);
    out.role[r].accel.value = quantile(m.accel, kTopQuantile);
    out.role[r].lag.value = lag_s(m);
    out.role[r].turn.value = quantile(m.turn, kTopQuantile);
    out.role[r].decisions = m.speed.size();
    return m;
  };
  std::vector<const Track*> by_role[2];
  for (const Track& t : tracks) by_role[static_cast<int>(t.role)].push_back(&t);
  Measures all;
  for (int r = 0; r < 2; ++r) {
    Measures m = estimate(by_role[r], r, f);
    all.vel_error2.insert(all.vel_error2.end(), m.vel_error2.begin(), m.vel_error2.end());
  }
  f.velocity_noise.value = velocity_noise(all);
  Rng rng(1);
  std::vector<double> boot[2][4], noise;
  for (int b = 0; b < kBootstrap; ++b) {
    Fit g;
    Measures pooled;
    for (int r = 0; r < 2; ++r) {
      if (by_role[r].empty()) continue;
      std::vector<const Track*> pick;
      for (std::size_t i = 0; i < by_role[r].size(); ++i)
        pick.push_back(by_role[r][rng.below(static_cast<std::uint32_t>(by_role[r].size()))]);
      Measures m = estimate(pick, r, g);
      pooled.vel_error2.insert(pooled.vel_error2.end(), m.vel_error2.begin(), m.vel_error2.end());
      boot[r][0].push_back(g.role[r].speed.value);
      boot[r][1].push_back(g.role[r].accel.value);
      boot[r][2].push_back(g.role[r].lag.value);
      boot[r][3].push_back(g.role[r].turn.value);
    }
    noise.push_back(velocity_noise(pooled));
  }
  auto interval = [](Estimate& e, std::vector<double> v) {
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
  return f;
}

int run_fit(const FitArgs& a) {
  double period = 0;
  const std::vector<Track> tracks = read_logs(a.logs, period);
  const Fit f = fit(tracks, period);
  auto est = [](const Estimate& e) { return nlohmann::ordered_json{{"value", e.value}, {"ci95", {e.lo, e.hi}}}; };
  if (a.json) {
    nlohmann::ordered_json out = {{"logs", a.logs}, {"decision_period_s", f.period}, {"robot_trials", f.robots_tracks}};
    for (Role role : {Role::kAttacker, Role::kDefender}) {
      const RoleFit& r = f.role[static_cast<int>(role)];
      if (r.decisions == 0) continue;
      out[std::string(to_string(role))] = {{"decisions", r.decisions},
                                           {"max_speed_mm_s", est(r.speed)},
                                           {"max_accel_mm_s2", est(r.accel)},
                                           {"lag_s", est(r.lag)}};
      if (std::isfinite(r.turn.value)) out[std::string(to_string(role))]["max_turn_rate_rad_s"] = est(r.turn);
    }
    out["observation"] = {{"velocity_noise_mm_s", est(f.velocity_noise)}};
    fmt::print("{}\n", out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace));
    return 0;
  }
  fmt::print("# keepout fit: {} robot-trials from {} log(s), decisions every {:.3f} s\n", f.robots_tracks,
             a.logs.size(), f.period);
  fmt::print("# the game keys this rig played, as measured; [95% interval] from {} resamples of the trials\n",
             kBootstrap);
  auto line = [](std::string_view key, const Estimate& e, int digits, std::string_view what) {
    fmt::print("{} = {:.{}f}{:>{}}# [{:.{}f}, {:.{}f}] {}\n", key, e.value, digits, "",
               std::max<int>(1, 28 - static_cast<int>(key.size()) - 8), e.lo, digits, e.hi, digits, what);
  };
  for (Role role : {Role::kAttacker, Role::kDefender}) {
    const RoleFit& r = f.role[static_cast<int>(role)];
    if (r.decisions == 0) continue;
    fmt::print("\n[{}]  # {} decision periods in play\n", to_string(role), r.decisions);
    line("max_speed_mm_s", r.speed, 0, "the 99th percentile of the speed over a decision period");
    line("max_accel_mm_s2", r.accel, 0, "... of the acceleration over two periods each side (an upper bound)");
    if (std::isfinite(r.lag.value))
      fmt::print("# its robots were {:.3f} s [{:.3f}, {:.3f}] behind their reference robots (the lag the game's "
                 "timing.latency_s would model)\n", r.lag.value, r.lag.lo, r.lag.hi);
    if (std::isfinite(r.turn.value))
      fmt::print("# they turned at up to {:.2f} rad/s [{:.2f}, {:.2f}] over a decision period (the 99th "
                 "percentile; a differential-drive car spins at 2 robots.wheel_speed_mm_s / robots.wheel_base_mm)\n",
                 r.turn.value, r.turn.lo, r.turn.hi);
  }
  fmt::print("\n[observation]\n");
  line("velocity_noise_mm_s", f.velocity_noise, 0,
       "RMS of the tracked velocity against the positions' central difference");
  return 0;
}

}  // namespace

Action add_fit(CLI::App& app) {
  auto* sub = app.add_subcommand("fit", "measure a rig's game from robot session logs (keepout robot --log): each "
                                        "role's top speed and acceleration, its lag and turn rate, the tracks' velocity error");
  auto a = std::make_shared<FitArgs>();
  sub->add_option("logs", a->logs, "JSON-lines logs of keepout robot or keepout transfer (--log)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_flag("--json", a->json, "print one JSON object");
  return [sub, a]() {
    if (!sub->parsed()) return -1;
    return run_fit(*a);
  };
}

}  // namespace keepout::cli
