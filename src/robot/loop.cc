// keepout robot: the closed loop of the report's Fig. 3
#include "keepout/robot_loop.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "keepout/learn.h"

namespace keepout::robot {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kSimStep_s = 0.005;      // the simulated bricks' bodies move in steps this long
constexpr double kAtStart_mm = 40.0;      // a reset is done when every robot is this close to its start
constexpr double kSettled_mm_s = 120.0;   // ... and this slow (a still robot's estimated speed is noisy)

// one robot of the session: its brick (if any) and, with a simulated brick,
// the stand-in's state
struct Unit {
  RobotSpec spec;
  std::unique_ptr<SimBrick> sim;
  std::unique_ptr<PtyBrick> pty;
  std::unique_ptr<Brick> brick;
  Pose still;  // a robot without a brick, in the simulated rig: where it was put
  WheelPowers sent{-1000, -1000};
};

class Rig {
 public:
  Rig(const SessionConfig& cfg) : cfg_(cfg), synthetic_(cfg.source == "synthetic") {
    for (const RobotSpec& s : cfg.robots) {
      Unit u;
      u.spec = s;
      const bool sim = s.brick == "sim";
      if (sim != synthetic_ && s.brick != "none")
        throw std::invalid_argument(
            fmt::format("{}: robot with marker {} has brick \"{}\" but the camera is \"{}\": simulated bricks "
                        "go with the synthetic camera, real bricks with a real one",
                        cfg.source_name, s.marker, s.brick, cfg.source));
      if (sim) {
        u.sim = std::make_unique<SimBrick>(cfg.drive, Pose{});
        u.pty = std::make_unique<PtyBrick>(*u.sim);
        const std::string path = u.pty->slave_path();
        u.brick = std::make_unique<Brick>([path] { return open_serial(path); }, cfg.bricks);
      } else if (s.brick != "none") {
        const std::string b = s.brick;
        if (b.rfind("bt:", 0) == 0) {
          const std::string addr = b.substr(3);
          u.brick = std::make_unique<Brick>([addr] { return open_rfcomm(addr); }, cfg.bricks);
        } else {
          u.brick = std::make_unique<Brick>([b] { return open_serial(b); }, cfg.bricks);
        }
      }
      units_.push_back(std::move(u));
    }
    if (synthetic_) {
      camera_ = std::make_unique<vision::SyntheticCamera>(cfg.camera, cfg.game.game.sim.arena_width_mm,
                                                          cfg.game.game.sim.arena_height_mm);
    } else {
      source_ = vision::open_source(cfg.source, cfg.fps);
    }
  }

  bool synthetic() const { return synthetic_; }
  std::vector<Unit>& units() { return units_; }
  const vision::SyntheticCamera* camera() const { return camera_.get(); }

  // the next frame and its time (session seconds)
  bool frame(cv::Mat& img, double& t) {
    if (!synthetic_) {
      if (!source_->next(img, t)) return false;
      if (!t0_) t0_ = t;
      t -= *t0_;
      return true;
    }
    std::vector<vision::MarkerPose> poses;
    for (const Unit& u : units_) {
      const Pose p = u.sim ? u.sim->pose() : u.still;
      poses.push_back({u.spec.marker, p.pos, p.heading, false});
    }
    img = camera_->render(poses, sim_t_);
    t = sim_t_;
    return true;
  }

  // until session time t: simulated bricks move (synthetic) or the clock runs (real)
  void wait_until(double t) {
    if (!synthetic_) {
      if (!wall0_) wall0_ = Clock::now();
      std::this_thread::sleep_until(*wall0_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t)));
      return;
    }
    const SimConfig& s = cfg_.game.game.sim;
    // every telegram sent has been read by its simulated brick before the
    // world moves on, so a session replays bit for bit whatever the threads do
    for (Unit& u : units_) {
      if (!u.sim) continue;
      const auto deadline = Clock::now() + std::chrono::seconds(2);
      while (u.sim->telegrams() < u.brick->telegrams()) {
        if (Clock::now() > deadline)
          throw LinkError(fmt::format("{}: the simulated brick read {} of {} telegrams within 2 s", u.pty->slave_path(),
                                      u.sim->telegrams(), u.brick->telegrams()));
        std::this_thread::sleep_for(std::chrono::microseconds(50));
      }
    }
    while (sim_t_ + 1e-12 < t) {
      const double dt = std::min(kSimStep_s, t - sim_t_);
      for (Unit& u : units_)
        if (u.sim) u.sim->advance(dt);
      // robots do not pass through each other: overlapping ones are pushed
      // apart (half each; all of it when the other has no brick to move it),
      // then kept inside the arena's walls
      const double r = s.robot_radius_mm;
      for (std::size_t i = 0; i < units_.size(); ++i)
        for (std::size_t j = i + 1; j < units_.size(); ++j) {
          Unit &a = units_[i], &b = units_[j];
          if (!a.sim && !b.sim) continue;
          Pose pa = a.sim ? a.sim->pose() : a.still, pb = b.sim ? b.sim->pose() : b.still;
          const Vec2 d = pb.pos - pa.pos;
          const double len = norm(d);
          if (len >= 2 * r) continue;
          const Vec2 u = len > 1e-9 ? d * (1.0 / len) : Vec2{1, 0};
          const double push = 2 * r - len;
          const double share_a = !b.sim ? 1.0 : !a.sim ? 0.0 : 0.5;
          pa.pos = pa.pos - u * (push * share_a);
          pb.pos = pb.pos + u * (push * (1.0 - share_a));
          if (a.sim) a.sim->place(pa);
          if (b.sim) b.sim->place(pb);
        }
      for (Unit& u : units_) {
        if (!u.sim) continue;
        Pose p = u.sim->pose();
        const Vec2 c{std::clamp(p.pos.x, r, s.arena_width_mm - r), std::clamp(p.pos.y, r, s.arena_height_mm - r)};
        if (c.x != p.pos.x || c.y != p.pos.y) {
          p.pos = c;
          u.sim->place(p);
        }
      }
      sim_t_ += dt;
    }
  }

  double frame_period() const { return 1.0 / cfg_.fps; }

 private:
  const SessionConfig& cfg_;
  bool synthetic_;
  std::vector<Unit> units_;
  std::unique_ptr<vision::SyntheticCamera> camera_;
  std::unique_ptr<vision::FrameSource> source_;
  double sim_t_ = 0.0;
  std::optional<double> t0_;
  std::optional<Clock::time_point> wall0_;
};

nlohmann::json vec(Vec2 v) { return {std::round(v.x * 10) / 10, std::round(v.y * 10) / 10}; }

}  // namespace

std::array<Vec2, 4> corner_marker_positions(const SessionConfig& s) {
  const double w = s.game.game.sim.arena_width_mm, h = s.game.game.sim.arena_height_mm;
  if (!s.corner_positions_mm.empty()) return {s.corner_positions_mm[0], s.corner_positions_mm[1],
                                              s.corner_positions_mm[2], s.corner_positions_mm[3]};
  const double out = 0.5 * s.camera.corner_marker_mm + 40.0;  // as the synthetic camera puts them
  return {Vec2{-out, -out}, Vec2{w + out, -out}, Vec2{w + out, h + out}, Vec2{-out, h + out}};
}

vision::FieldCalibration pixel_calibration(const SessionConfig& s) {
  if (s.pixel_corners.empty()) return {};
  const double w = s.game.game.sim.arena_width_mm, h = s.game.game.sim.arena_height_mm;
  return vision::FieldCalibration({s.pixel_corners[0], s.pixel_corners[1], s.pixel_corners[2], s.pixel_corners[3]},
                                  {Vec2{0, 0}, Vec2{w, 0}, Vec2{w, h}, Vec2{0, h}});
}

SessionResult run_session(const SessionConfig& cfg_in, const std::atomic<bool>& stop,
                          const std::function<void(const cv::Mat&)>& on_frame) {
  SessionConfig cfg = cfg_in;
  if (cfg.robots.empty()) throw ConfigError(fmt::format("{}: robot: a session needs at least one [[robot]]", cfg.source_name));
  validate_session(cfg);
  int attackers = 0;
  for (const auto& r : cfg.robots) attackers += r.role == Role::kAttacker;
  cfg.game.game.attackers = attackers;
  cfg.game.game.defenders = static_cast<int>(cfg.robots.size()) - attackers;
  validate(cfg.game.game);
  const SimConfig& sim = cfg.game.game.sim;
  Rig rig(cfg);
  auto& units = rig.units();
  const std::size_t n = units.size();

  // the agents, seeded as keepout play and train seed them (Match): the
  // team's i-th attacker from derive_seed(seed, 1 + 2i), its i-th defender
  // from derive_seed(seed, 2 + 2i), the start positions from derive_seed(seed, 0)
  std::vector<std::unique_ptr<Agent>> agents;
  std::vector<Agent*> ptrs;
  const auto seed = static_cast<std::uint64_t>(cfg.game.experiment.seed);
  int in_team[2] = {0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const Role role = cfg.robots[i].role;
    const int member = in_team[static_cast<int>(role)]++;
    const std::uint64_t agent_seed =
        derive_seed(seed, static_cast<std::uint64_t>((role == Role::kAttacker ? 1 : 2) + 2 * member));
    agents.push_back(load_agent(cfg.robots[i].agent, role, cfg.game, agent_seed, cfg.learn));
    // session.learn = false: every learner plays frozen, a fresh one too
    if (!cfg.learn) agents.back()->set_frozen(true);
    ptrs.push_back(agents.back().get());
  }
  Trial trial(cfg.game.game, ptrs);
  Rng start_rng(derive_seed(seed, 0));

  std::vector<int> markers;
  for (const auto& r : cfg.robots) markers.push_back(r.marker);
  vision::Tracker tracker(cfg.tracker, markers);
  std::ofstream log;
  if (!cfg.log.empty()) {
    log.open(cfg.log, std::ios::app);
    if (!log) throw std::runtime_error(fmt::format("{}: cannot open the log for appending", cfg.log));
  }
  auto write_log = [&](const nlohmann::json& j) {
    if (log) log << j.dump() << "\n" << std::flush;
  };

  SessionResult result;
  const auto wall_start = Clock::now();
  long frames = 0;
  cv::Mat img;
  double t = 0.0;
  std::vector<vision::Detection> seen;

  auto send = [&](Unit& u, WheelPowers p) {
    if (!u.brick) return;
    if (p.left == u.sent.left && p.right == u.sent.right) return;
    u.brick->set_power(cfg.drive.left_port, p.left);
    u.brick->set_power(cfg.drive.right_port, p.right);
    u.sent = p;
    result.telegrams += 2;
  };
  auto stop_all = [&] {
    for (Unit& u : units) {
      if (!u.brick) continue;
      try {
        u.brick->stop_motors();
        ++result.telegrams;
      } catch (const std::exception&) {  // best effort; the Brick's destructor tries again
      }
      u.sent = {0, 0};
    }
  };
  // the game over the camera's view: the zone, the ball, and where each robot
  // is heading (its navigation point in a trial, its start point in a reset)
  std::vector<Vec2> heading_to(n);
  std::vector<bool> heading_set(n, false);
  auto annotate = [&](cv::Mat& o, const vision::FieldCalibration& c) {
    auto px = [&](Vec2 p) {
      const Vec2 q = c.to_image(p);
      return cv::Point(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    };
    std::vector<cv::Point> zone;
    for (int k = 0; k < 48; ++k) {
      const double a = 2 * kPi * k / 48;
      zone.push_back(px(sim.target() + Vec2{std::cos(a), std::sin(a)} * sim.zone_radius_mm));
    }
    cv::polylines(o, zone, true, cv::Scalar(200, 200, 0), 1, cv::LINE_AA);
    cv::circle(o, px(sim.target()), 4, cv::Scalar(0, 140, 255), cv::FILLED, cv::LINE_AA);
    for (std::size_t i = 0; i < n; ++i) {
      if (!heading_set[i] || !tracker.tracks()[i].usable()) continue;
      const cv::Scalar colour = cfg.robots[i].role == Role::kAttacker ? cv::Scalar(60, 180, 60) : cv::Scalar(200, 120, 40);
      cv::line(o, px(tracker.tracks()[i].pos), px(heading_to[i]), colour, 1, cv::LINE_AA);
      cv::drawMarker(o, px(heading_to[i]), colour, cv::MARKER_CROSS, 10, 2, cv::LINE_AA);
    }
  };
  // one frame: detections, tracks; false at the end of the source
  vision::FieldCalibration cal;
  auto next_frame = [&]() {
    rig.wait_until(t + (frames == 0 ? 0.0 : rig.frame_period()));
    if (!rig.frame(img, t)) return false;
    ++frames;
    seen = vision::detect_markers(img);
    if (cal.valid()) tracker.update(t, seen, cal);
    if (on_frame && cal.valid()) {
      cv::Mat o = vision::overlay(img, seen, tracker, cal);
      annotate(o, cal);
      on_frame(o);
    }
    for (Unit& u : units)
      if (u.brick) u.brick->keep_alive_if_due();
    return true;
  };
  // each role's top speed: session.max_speed_mm_s for the faster role, the
  // other in the game's ratio (the simulator's attacker is 1.5 times faster)
  std::vector<double> top_speed(n);
  const double fastest = std::max(sim.attacker.max_speed_mm_s, sim.defender.max_speed_mm_s);
  for (std::size_t i = 0; i < n; ++i)
    top_speed[i] = cfg.max_speed_mm_s * sim.limits(cfg.robots[i].role).max_speed_mm_s / fastest;
  auto pose_of = [&](std::size_t i) {
    const auto& s = tracker.tracks()[i];
    return Pose{s.pos, s.heading};
  };

  auto place = [&](const World& start, bool drive_there) {
    if (!rig.synthetic()) return;
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2 p = start.robots[i].pos;
      const Vec2 to_t = sim.target() - p;
      const Pose pose{p, std::atan2(to_t.y, to_t.x)};
      // robots without a brick are put there by hand; with a brick, at the
      // first trial or when a person resets them
      if (!units[i].sim) units[i].still = pose;
      else if (!drive_there) units[i].sim->place(pose);
    }
  };
  World start = start_world(cfg.game.game, start_rng);
  place(start, false);  // before calibrating: nobody stands on a corner marker
  try {
    // calibration: the configured pixels, or the corner markers
    cal = pixel_calibration(cfg);
    if (!cal.valid()) {
      const std::array<Vec2, 4> at = corner_marker_positions(cfg);
      for (int k = 0; k < 50 && !cal.valid(); ++k) {
        if (!next_frame()) break;
        if (auto c = vision::FieldCalibration::from_markers(seen, cfg.corner_markers, at)) cal = *c;
      }
      if (!cal.valid()) {
        std::string ids;
        for (const auto& d : seen) ids += (ids.empty() ? "" : ", ") + std::to_string(d.id);
        throw std::runtime_error(fmt::format("calibration: corner markers {}, {}, {}, {} not all seen in {} frames of "
                                             "{} (last frame showed: {})",
                                             cfg.corner_markers[0], cfg.corner_markers[1], cfg.corner_markers[2],
                                             cfg.corner_markers[3], frames, cfg.source, ids.empty() ? "none" : ids));
      }
    }
    write_log({{"event", "calibrated"}, {"t", t}, {"frames", frames}});

    for (int k = 0; k < cfg.trials && !stop; ++k) {
      SessionTrial st;
      // --- reset: to new start points ---
      if (k > 0) {
        start = start_world(cfg.game.game, start_rng);
        place(start, cfg.reset == ResetMode::kDrive);
      }
      if (cfg.reset == ResetMode::kKey && !rig.synthetic()) {
        fmt::print(stderr, "keepout robot: trial {}: place the robots at their start points, then press Enter:", k + 1);
        for (std::size_t i = 0; i < n; ++i)
          fmt::print(stderr, " {}@({:.0f}, {:.0f})", cfg.robots[i].marker, start.robots[i].pos.x, start.robots[i].pos.y);
        fmt::print(stderr, "\n");
        std::string line;
        std::getline(std::cin, line);
      }
      // drive there (also after a manual placement: it settles the tracks)
      const double reset_t0 = t;
      bool ready = false;
      while (!stop && next_frame()) {
        bool all = true;
        for (std::size_t i = 0; i < n; ++i) {
          const auto& s = tracker.tracks()[i];
          if (!s.usable()) {
            all = false;
            send(units[i], {0, 0});
            continue;
          }
          const Vec2 goal = start.robots[i].pos;
          heading_to[i] = goal;
          heading_set[i] = true;
          const bool there = distance(s.pos, goal) <= kAtStart_mm;
          if (!units[i].brick) continue;  // nothing to drive: it is where it is
          if (!there || norm(s.vel) > kSettled_mm_s) all = false;
          send(units[i], there ? WheelPowers{} : drive_to(cfg.drive, pose_of(i), goal, top_speed[i]));
        }
        if (all && t - reset_t0 > 0.2) {
          ready = true;
          break;
        }
        if (t - reset_t0 > cfg.reset_timeout_s) break;
      }
      stop_all();
      if (stop) break;
      if (!ready) {
        st.aborted = true;
        std::string who;
        for (std::size_t i = 0; i < n; ++i) {
          const auto& s = tracker.tracks()[i];
          who += fmt::format("; robot {} {} {:.0f} mm from its start at {:.0f} mm/s", cfg.robots[i].marker,
                             to_string(s.status), distance(s.pos, start.robots[i].pos), norm(s.vel));
        }
        st.why = fmt::format("reset: not every robot reached its start point within {} s{}", cfg.reset_timeout_s, who);
        result.trials.push_back(st);
        ++result.aborted;
        write_log({{"event", "trial"}, {"trial", k + 1}, {"aborted", st.why}});
        continue;
      }
      // --- the trial ---
      std::vector<Vec2> pos(n), vel(n);
      for (std::size_t i = 0; i < n; ++i) pos[i] = tracker.tracks()[i].pos;
      trial.begin_measured(pos);
      const double t0 = t;
      double next_decision = t0;
      double lost_since = -1;
      bool running = true;
      while (running && !stop && next_frame()) {
        bool all = true;
        for (std::size_t i = 0; i < n; ++i) {
          pos[i] = tracker.tracks()[i].pos;
          vel[i] = tracker.tracks()[i].vel;
          if (!tracker.tracks()[i].usable() && !trial.world().robots[i].impeded) all = false;
        }
        if (!all) {  // someone is lost: hold still and wait
          if (lost_since < 0) lost_since = t;
          for (Unit& u : units) send(u, {0, 0});
          if (t - lost_since > cfg.lost_timeout_s) {
            st.aborted = true;
            st.why = fmt::format("a robot was lost for {} s", cfg.lost_timeout_s);
            break;
          }
          continue;
        }
        lost_since = -1;
        if (t + 1e-9 >= next_decision) {
          const auto tick = static_cast<std::int64_t>(std::llround((t - t0) / sim.tick_s));
          running = trial.measure(pos, vel, tick);
          next_decision += sim.decision_period_s;
          nlohmann::json robots = nlohmann::json::array();
          for (std::size_t i = 0; i < n; ++i)
            robots.push_back({{"marker", cfg.robots[i].marker},
                              {"pos", vec(pos[i])},
                              {"vel", vec(vel[i])},
                              {"action", trial.actions()[i]},
                              {"nav", vec(trial.world().robots[i].nav_point)},
                              {"impeded", trial.world().robots[i].impeded}});
          write_log({{"event", "decision"}, {"trial", k + 1}, {"t", std::round((t - t0) * 1000) / 1000}, {"robots", robots}});
          if (!running) break;
        }
        for (std::size_t i = 0; i < n; ++i) {
          const Robot& r = trial.world().robots[i];
          heading_to[i] = r.nav_point;
          send(units[i], r.impeded ? WheelPowers{} : drive_to(cfg.drive, pose_of(i), r.nav_point, top_speed[i]));
        }
      }
      stop_all();
      if (stop && trial.result().outcome == Outcome::kRunning) break;
      if (st.aborted || trial.result().outcome == Outcome::kRunning) {
        if (!st.aborted) {
          st.aborted = true;
          st.source_ended = true;
          st.why = "the camera's frames ended";
        }
        ++result.aborted;
        write_log({{"event", "trial"}, {"trial", k + 1}, {"aborted", st.why}});
        result.trials.push_back(st);
        if (st.source_ended) break;
        continue;
      }
      st.outcome = trial.result().outcome;
      st.duration_s = trial.result().duration_s;
      st.decisions = trial.result().decisions;
      (st.outcome == Outcome::kAttackerWins ? result.attacker_wins : result.defender_wins) += 1;
      result.trials.push_back(st);
      write_log({{"event", "trial"},
                 {"trial", k + 1},
                 {"outcome", std::string(to_string(st.outcome))},
                 {"duration_s", st.duration_s},
                 {"decisions", st.decisions}});
    }
  } catch (...) {
    stop_all();
    throw;
  }
  stop_all();
  const double wall = std::chrono::duration<double>(Clock::now() - wall_start).count();
  result.frame_rate = wall > 0 ? static_cast<double>(frames) / wall : 0.0;
  if (!cfg.save_dir.empty() && cfg.learn) {
    std::filesystem::create_directories(cfg.save_dir);
    for (std::size_t i = 0; i < n; ++i)
      if (const auto* la = dynamic_cast<const LearningAgent*>(agents[i].get()))
        save_checkpoint(*la, fmt::format("{}/robot{}_{}.ckpt", cfg.save_dir, i + 1, to_string(cfg.robots[i].role)));
  }
  return result;
}

}  // namespace keepout::robot
