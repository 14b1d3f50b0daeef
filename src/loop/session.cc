// keepout robot: the closed loop of the report's Fig. 3. A Session plays the
// game's trials through a Rig (rig.h), which answers everything that depends
// on the back end
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "keepout/learn.h"
#include "keepout/session_log.h"
#include "loop/rig.h"

namespace keepout::robot {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kAtStart_mm = 40.0;      // a reset is done when every robot is this close to its start
constexpr double kSettled_mm_s = 120.0;   // ... and this slow (a still robot's estimated speed is noisy)
constexpr double kFacing_rad = 0.15;      // ... and, a car, facing the ball within this (8.6 degrees)
constexpr double kMinReset_s = 0.2;       // ... and has lasted this long, so that the tracks have settled
constexpr double kDecisionSlack_s = 1e-9;  // a frame this close before a decision's time is the decision's
constexpr int kZoneSegments = 48;         // the zone's circle on the overlay

// the log could not be written: the session ends, keeping what it played
struct LogFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};


// One session: calibration, then per trial a reset to new start points and the
// trial itself, with the log. Every frame goes through next_frame.
class Session {
 public:
  Session(const SessionConfig& cfg, const std::atomic<bool>& stop, const std::function<void(const cv::Mat&)>& on_frame);
  SessionResult run();

 private:
  void calibrate();
  // the robots to `start`: placed by the rig (synthetic, replacement), by
  // hand (key), or driven there; empty when every one is there and still,
  // else why not
  std::string reset(const World& start, int k);
  // one trial from where the robots stand; nullopt when stopped by a signal
  std::optional<SessionTrial> play(int k);
  // waits for the next frame, tracks it, shows it; false at the end of the source
  bool next_frame();
  void annotate(cv::Mat& o, const vision::FieldCalibration& cal) const;
  void log(const nlohmann::json& j);
  void log_trial(int k, const SessionTrial& st);
  void log_line(const std::string& line);
  void save_learners() const;
  const std::vector<vision::TrackState>& tracks() const { return rig_->tracks(); }

  const SessionConfig& cfg_;
  const SimConfig& sim_;
  const std::atomic<bool>& stop_;
  const std::function<void(const cv::Mat&)>& on_frame_;
  std::unique_ptr<Rig> rig_;
  std::size_t n_;
  std::vector<std::unique_ptr<Agent>> agents_;
  std::unique_ptr<FrozenPlay> frozen_;  // session.learn = false (ends before the agents do)
  std::unique_ptr<Trial> trial_;
  Rng start_rng_;
  // advances the reference robots to session time t (the trial started at t0)
  void advance_guide(double t, double t0);
  // the velocity that takes robot i after its reference robot, braking for
  // the walls and (a defender) the zone as a rig's robot must
  Vec2 follow(std::size_t i) const;
  // each robot's top speed: its role's in the game (run_session checked that
  // the rig's limit, session.max_speed_mm_s, allows it)
  double top_speed(std::size_t i) const { return sim_.limits(cfg_.robots[i].role).max_speed_mm_s; }
  // the reference robots: the simulator's, moved by its own physics (with no
  // latency of its own: the rig has its own) from where the robots stand at a
  // trial's start, towards each decision's navigation points (one further
  // than drive.leash_mm from its robot at a decision starts again from it);
  // the rig's robots follow them, so that they drive as the game's robots do,
  // zone rule, walls and obstacles included
  SimConfig guide_sim_;
  World guide_;
  std::vector<Command> guide_commands_;  // the last decision's, for the reference's first tick
  std::vector<Vec2> heading_to_;    // drawn: where each robot is heading (nav point, or start in a reset)
  std::vector<bool> heading_set_;
  std::ofstream log_;
  SessionResult result_;
  double t_ = 0.0;  // session time of the last frame
  bool source_ended_ = false;  // the camera's frames (or the vision datagrams) ended
  long logged_refused_ = 0;    // the rig's refused input, as far as the log has it
  long logged_errors_ = 0;     // the simulator's errors, likewise
  RigCounts::Refused logged_by_{};  // ... by reason
  using Reasons = std::array<bool, std::tuple_size_v<RigCounts::Refused>>;
  Reasons last_reasons_{};  // the reasons the last batch had
  // the next trial's start positions, drawn from the start stream exactly as
  // Env::reset draws them (with observation errors it also draws its
  // errors' generator), so that trial k starts where keepout play's trial k
  // of the same seed does
  // the next trial's start, drawn as every trial's (draw_trial_start): the
  // rig's robots take the places; its own physics, not the drawn dynamics, moves them
  World next_start() {
    World w;
    (void)draw_trial_start(cfg_.game.game, start_rng_, nullptr, w, trial_game_);
    return w;
  }
  GameConfig trial_game_;  // the dynamics a start draws (randomize.*), unused on a rig
  const std::string& source_end() const { return rig_->traits().source_end; }
  const std::string& name(std::size_t i) const { return rig_->traits().names[i]; }
};

}  // namespace

Config session_game(const SessionConfig& cfg) {
  Config game = cfg.game;
  int attackers = 0;
  for (const auto& r : cfg.robots) attackers += r.role == Role::kAttacker;
  game.game.attackers = attackers;
  game.game.defenders = static_cast<int>(cfg.robots.size()) - attackers;
  return game;
}

namespace {

Session::Session(const SessionConfig& cfg, const std::atomic<bool>& stop,
                 const std::function<void(const cv::Mat&)>& on_frame)
    : cfg_(cfg),
      sim_(cfg.game.game.sim),
      stop_(stop),
      on_frame_(on_frame),
      rig_(make_rig(cfg)),
      n_(cfg.robots.size()),
      start_rng_(match_start_seed(static_cast<std::uint64_t>(cfg.game.experiment.seed))),
      heading_to_(n_),
      heading_set_(n_, false) {
  // the agents, built as keepout play and experiments build them (make_match_agents:
  // each robot's agent, a team of one name whole, with cooperation.*)
  std::vector<std::string> names;
  for (const RobotSpec& r : cfg.robots) names.push_back(r.agent);
  agents_ = make_match_agents(cfg.game, names, static_cast<std::uint64_t>(cfg.game.experiment.seed), cfg.learn);
  std::vector<Agent*> ptrs;
  for (auto& a : agents_) ptrs.push_back(a.get());
  // session.learn = false: every learner plays frozen, a fresh one too
  if (!cfg.learn) frozen_ = std::make_unique<FrozenPlay>(ptrs);
  trial_ = std::make_unique<Trial>(cfg.game.game, ptrs);
  std::vector<Role> roles;
  for (const RobotSpec& r : cfg.robots) roles.push_back(r.role);
  guide_sim_ = sim_;
  guide_sim_.latency_s = 0.0;
  guide_ = make_world(guide_sim_, roles, std::vector<Vec2>(n_));
  if (!cfg.log.empty()) {
    log_.open(cfg.log, std::ios::app);
    if (!log_) throw std::runtime_error(fmt::format("{}: cannot open the log for appending", cfg.log));
  }
}

void Session::log(const nlohmann::json& j) {
  if (!cfg_.log.empty()) log_line(j.dump());
}

void Session::log_line(const std::string& line) {
  if (cfg_.log.empty()) return;
  errno = 0;
  log_ << line << "\n" << std::flush;
  // a full disk, /dev/full, a file system gone read-only: the session ends
  // (LogFailure, caught in run) rather than play on without the record asked for
  if (!log_)
    throw LogFailure(fmt::format("{}: cannot write the log: {}", cfg_.log,
                                 errno != 0 ? std::strerror(errno) : "the stream failed"));
}

void Session::log_trial(int k, const SessionTrial& st) {
  TrialRecord t;
  t.trial = k + 1;
  if (st.aborted) {
    t.aborted = st.why;
  } else {
    t.outcome = st.outcome;
    t.duration_s = st.duration_s;
    t.decisions = st.decisions;
  }
  log_line(encode_trial(t));
}

// the game over the camera's view: the zone, the ball, and where each robot
// is heading (its navigation point in a trial, its start point in a reset)
void Session::annotate(cv::Mat& o, const vision::FieldCalibration& cal) const {
  auto px = [&](Vec2 p) {
    const Vec2 q = cal.to_image(p);
    return cv::Point(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
  };
  std::vector<cv::Point> zone;
  for (int k = 0; k < kZoneSegments; ++k) {
    const double a = 2 * kPi * k / kZoneSegments;
    zone.push_back(px(sim_.target() + Vec2{std::cos(a), std::sin(a)} * sim_.zone_radius_mm));
  }
  cv::polylines(o, zone, true, cv::Scalar(200, 200, 0), 1, cv::LINE_AA);
  cv::circle(o, px(sim_.target()), 4, cv::Scalar(0, 140, 255), cv::FILLED, cv::LINE_AA);
  for (std::size_t i = 0; i < n_; ++i) {
    if (!heading_set_[i] || !tracks()[i].usable()) continue;
    const cv::Scalar colour = cfg_.robots[i].role == Role::kAttacker ? cv::Scalar(60, 180, 60) : cv::Scalar(200, 120, 40);
    cv::line(o, px(tracks()[i].pos), px(heading_to_[i]), colour, 1, cv::LINE_AA);
    cv::drawMarker(o, px(heading_to_[i]), colour, cv::MARKER_CROSS, 10, 2, cv::LINE_AA);
  }
}

bool Session::next_frame() {
  const bool more = rig_->next(t_);
  // input the rig refused: a line of the log for each reason in the batch
  // just read (a session that fell behind reads many frames at once), while
  // there are up to 20, then one a thousand, and one whenever a reason comes
  // that the batch before did not have
  if (const RigCounts c = rig_->counts(); c.refused > logged_refused_) {
    const long r = c.refused;
    Reasons reasons{};
    for (std::size_t i = 0; i < reasons.size(); ++i) {
      reasons[i] = c.refused_by[i] > logged_by_[i];
      if (reasons[i] && (r <= 20 || r / 1000 > logged_refused_ / 1000 || !last_reasons_[i]))
        log({{"event", "input_refused"}, {"t", t_}, {"why", ssl::kRefusalNames[i].first}, {"refused_so_far", r}});
    }
    logged_refused_ = r;
    logged_by_ = c.refused_by;
    last_reasons_ = reasons;
  }
  // the simulator's errors (simulation protocol): a line each while there are up to 20, then one a thousand
  if (const RigCounts c = rig_->counts(); c.simulator_errors > logged_errors_) {
    if (c.simulator_errors <= 20 || c.simulator_errors / 1000 > logged_errors_ / 1000)
      log({{"event", "simulator_error"}, {"t", t_}, {"why", c.simulator_error}, {"errors_so_far", c.simulator_errors}});
    logged_errors_ = c.simulator_errors;
  }
  if (!more) {
    source_ended_ = true;
    return false;
  }
  if (on_frame_) {
    RigView v = rig_->view();
    if (!v.image.empty()) {
      annotate(v.image, v.calibration);
      on_frame_(v.image);
    }
  }
  return true;
}

void Session::calibrate() {
  const std::string by = rig_->calibrate(t_);
  log({{"event", "calibrated"}, {"t", t_}, {"frames", rig_->counts().frames}, {"by", by}});
}

std::string Session::reset(const World& start, int k) {
  // a person places them, unless the rig does (a simulated world)
  if (cfg_.reset == ResetMode::kKey && !rig_->traits().places_robots) {
    fmt::print(stderr, "keepout robot: trial {}: place the robots at their start points, then press Enter:", k + 1);
    for (std::size_t i = 0; i < n_; ++i)
      fmt::print(stderr, " {}@({:.0f}, {:.0f})", name(i), start.robots[i].pos.x, start.robots[i].pos.y);
    fmt::print(stderr, "\n");
    std::string line;
    std::getline(std::cin, line);
  }
  // drive there (also after a manual placement: it settles the tracks)
  const double t0 = t_;
  bool ready = false;
  std::vector<bool> turning(n_, false);  // a car that arrived, turning to face the ball
  while (!stop_ && next_frame()) {
    bool all = true;
    for (std::size_t i = 0; i < n_; ++i) {
      const auto& s = tracks()[i];
      if (!s.usable()) {
        all = false;
        rig_->hold(i);
        continue;
      }
      const Vec2 goal = start.robots[i].pos;
      heading_to_[i] = goal;
      heading_set_[i] = true;
      const double off = distance(s.pos, goal);
      const bool there = off <= kAtStart_mm;
      if (!rig_->drives(i)) continue;  // nothing to drive: it is where it is
      // a car starts its trial facing the ball, as the simulator's do
      const Vec2 to_ball = sim_.target() - s.pos;
      const bool facing = sim_.drive != DriveModel::kDifferential ||
                          std::abs(wrap_angle(std::atan2(to_ball.y, to_ball.x) - s.heading)) <= kFacing_rad;
      if (!there || !facing || norm(s.vel) > kSettled_mm_s) all = false;
      if (there && facing)
        rig_->hold(i);
      else if (there && (turning[i] || off <= cfg_.drive.arrive_mm)) {
        // it turns on the spot once it has arrived, and goes on turning while
        // it is there (turning moves the marker a little)
        turning[i] = true;
        rig_->face(i, sim_.target());
      } else {
        turning[i] = false;
        rig_->drive(i, goal, top_speed(i));
      }
    }
    if (all && t_ - t0 > kMinReset_s) {
      ready = true;
      break;
    }
    if (t_ - t0 > cfg_.reset_timeout_s) break;
  }
  rig_->stop_all();
  if (ready || stop_) return {};
  std::string who;
  for (std::size_t i = 0; i < n_; ++i) {
    const auto& s = tracks()[i];
    who += fmt::format("; robot {} {} {:.0f} mm from its start at {:.0f} mm/s", name(i),
                       to_string(s.status), distance(s.pos, start.robots[i].pos), norm(s.vel));
  }
  return fmt::format("reset: not every robot reached its start point within {} s{}", cfg_.reset_timeout_s, who);
}

Vec2 Session::follow(std::size_t i) const {
  const Robot& g = guide_.robots[i];
  const Role role = cfg_.robots[i].role;
  // up to drive.catch_up times the role's speed, within the rig's limit: a
  // robot behind a reference driving at the role's top speed must be a little
  // faster to catch it up (at the role's speed a defender's car stayed 0.13 s behind)
  const Vec2 v = follow_velocity(cfg_.drive, tracks()[i].pos, Reference{g.pos, g.vel},
                                 std::min(cfg_.max_speed_mm_s, cfg_.drive.catch_up * top_speed(i)));
  return brake_for_rules(sim_, role, tracks()[i].pos, v, sim_.limits(role).max_accel_mm_s2, cfg_.drive.lead_s);
}

void Session::advance_guide(double t, double t0) {
  const auto tick = static_cast<std::int64_t>(std::llround((t + cfg_.drive.lead_s - t0) / sim_.tick_s));
  while (guide_.tick < tick) {
    move_robots(guide_sim_, guide_, guide_commands_);
    guide_commands_.clear();
  }
}

std::optional<SessionTrial> Session::play(int k) {
  Trial& trial = *trial_;
  SessionTrial st;
  std::vector<Vec2> pos(n_), vel(n_);
  for (std::size_t i = 0; i < n_; ++i) pos[i] = tracks()[i].pos;
  trial.begin_measured(pos);
  const double t0 = t_;
  double next_decision = t0;
  double lost_since = -1;
  bool running = true;
  for (std::size_t i = 0; i < n_; ++i) {
    Robot& g = guide_.robots[i];
    g = Robot{};
    g.role = cfg_.robots[i].role;
    g.pos = g.nav_point = pos[i];
    g.heading = tracks()[i].heading;  // a car's reference starts as the car stands
  }
  guide_.tick = 0;
  guide_commands_.clear();
  while (running && !stop_ && next_frame()) {
    bool all = true;
    for (std::size_t i = 0; i < n_; ++i) {
      pos[i] = tracks()[i].pos;
      vel[i] = tracks()[i].vel;
      if (!tracks()[i].usable() && !trial.world().robots[i].impeded) all = false;
    }
    if (!all) {  // someone is lost: hold still and wait
      if (lost_since < 0) lost_since = t_;
      for (std::size_t i = 0; i < n_; ++i) rig_->hold(i);
      if (t_ - lost_since > cfg_.lost_timeout_s) {
        st.aborted = true;
        st.why = fmt::format("a robot was lost for {} s", cfg_.lost_timeout_s);
        break;
      }
      continue;
    }
    lost_since = -1;
    const auto tick = static_cast<std::int64_t>(std::llround((t_ - t0) / sim_.tick_s));
    if (t_ + kDecisionSlack_s < next_decision) {
      // between decisions the rules are judged at every frame, as the
      // simulator judges them at every tick
      running = trial.judge_measured(pos, vel, tick);
    } else {
      running = trial.measure(pos, vel, tick);
      next_decision += sim_.decision_period_s;
      if (running) {
        // the reference robots head for the new navigation points; one that
        // its robot has fallen behind (pushed, held, lost a while) starts
        // again from the robot's measured state
        guide_commands_.clear();
        for (std::size_t i = 0; i < n_; ++i) {
          Robot& g = guide_.robots[i];
          const Robot& r = trial.world().robots[i];
          g.impeded = r.impeded;
          if (r.impeded) {
            g.vel = {};
            continue;
          }
          if (distance(g.pos, pos[i]) > cfg_.drive.leash_mm) {
            g.pos = g.nav_point = pos[i];
            g.vel = vel[i];
            g.heading = tracks()[i].heading;
            g.path.clear();
            ++result_.guide_resets;
          }
          guide_commands_.push_back({static_cast<int>(i), r.nav_point});
        }
      }
      if (!cfg_.log.empty()) {  // the session record (session_log.h)
        DecisionRecord d;
        d.trial = k + 1;
        d.t = t_ - t0;
        for (std::size_t i = 0; i < n_; ++i) {
          LoggedRobot r;
          const nlohmann::json& id = rig_->traits().ids[i];  // its marker, or its team and id
          if (id.contains("marker")) r.marker = id["marker"].get<int>();
          if (id.contains("team")) r.team = id["team"].get<std::string>();
          if (id.contains("id")) r.id = id["id"].get<int>();
          r.role = cfg_.robots[i].role;
          r.pos = pos[i];
          r.vel = vel[i];
          r.heading = tracks()[i].heading;
          r.action = trial.actions()[i];
          r.nav = trial.world().robots[i].nav_point;
          // where its reference robot was at this time (it is followed drive.lead_s ahead)
          r.ref = guide_.robots[i].pos - guide_.robots[i].vel * cfg_.drive.lead_s;
          r.impeded = trial.world().robots[i].impeded;
          d.robots.push_back(std::move(r));
        }
        log_line(encode_decision(d));
      }
    }
    if (!running) break;
    advance_guide(t_, t0);
    for (std::size_t i = 0; i < n_; ++i) {
      const Robot& r = trial.world().robots[i];
      heading_to_[i] = r.nav_point;
      if (r.impeded)
        rig_->hold(i);
      else
        rig_->command(i, follow(i));
    }
  }
  rig_->stop_all();
  if (stop_ && trial.result().outcome == Outcome::kRunning) return std::nullopt;
  if (st.aborted || trial.result().outcome == Outcome::kRunning) {
    if (!st.aborted) {
      st.aborted = true;
      st.source_ended = true;
      st.why = source_end();
    }
    return st;
  }
  st.outcome = trial.result().outcome;
  st.duration_s = trial.result().duration_s;
  st.decisions = trial.result().decisions;
  return st;
}

void Session::save_learners() const {
  if (cfg_.save.empty() || !cfg_.learn) return;
  std::filesystem::create_directories(cfg_.save);
  for (std::size_t i = 0; i < n_; ++i)  // the agents that learn; the others have nothing to save
    save_checkpoint(*agents_[i], fmt::format("{}/robot{}_{}.ckpt", cfg_.save, i + 1, to_string(cfg_.robots[i].role)));
}

SessionResult Session::run() {
  const auto wall_start = Clock::now();
  World start = next_start();
  rig_->place(start, false);  // before calibrating: nobody stands on a corner marker
  try {
    calibrate();
    for (int k = 0; k < cfg_.trials && !stop_; ++k) {
      if (k > 0) {
        start = next_start();
        rig_->place(start, cfg_.reset == ResetMode::kDrive);
      }
      const std::string not_ready = reset(start, k);
      if (stop_) break;
      if (!not_ready.empty() || source_ended_) {
        SessionTrial st;
        st.aborted = true;
        // the source ended during the reset: so does the session (a reset
        // for each trial left would find it ended, one quiet time-out each)
        st.source_ended = source_ended_;
        st.why = source_ended_ ? fmt::format("{} during the reset", source_end()) : not_ready;
        result_.trials.push_back(st);
        ++result_.aborted;
        log_trial(k, st);
        if (source_ended_) break;
        continue;
      }
      const std::optional<SessionTrial> st = play(k);
      if (!st) break;  // stopped by a signal
      result_.trials.push_back(*st);
      if (st->aborted)
        ++result_.aborted;
      else
        (st->outcome == Outcome::kAttackerWins ? result_.attacker_wins : result_.defender_wins) += 1;
      log_trial(k, *st);
      if (st->aborted && st->source_ended) break;
    }
  } catch (const LogFailure& e) {
    result_.failure = e.what();  // the trials played are kept: in the result, and saved below
  } catch (...) {
    rig_->stop_all();
    throw;
  }
  rig_->stop_all();
  const RigCounts c = rig_->counts();
  result_.telegrams = c.sent;
  result_.vision_refused_frames = c.refused_frames;
  result_.vision_left_out_robots = c.left_out_robots;
  result_.vision_resyncs = c.resyncs;
  result_.simulator_feedback = c.feedback;
  result_.simulator_errors = c.simulator_errors;
  result_.simulator_error = c.simulator_error;
  result_.tracking_rmse_mm = c.tracking_rmse_mm;
  result_.velocity_rmse_mm_s = c.velocity_rmse_mm_s;
  result_.latency_ms = c.latency_ms;
  const double wall = std::chrono::duration<double>(Clock::now() - wall_start).count();
  result_.frame_rate = wall > 0 ? static_cast<double>(c.frames) / wall : 0.0;
  try {
    save_learners();
  } catch (const std::exception& e) {
    const std::string why = fmt::format("cannot save the learners' checkpoints in {}: {}", cfg_.save, e.what());
    result_.failure = result_.failure.empty() ? why : result_.failure + "; " + why;
  }
  return result_;
}

}  // namespace

std::unique_ptr<Rig> make_rig(const SessionConfig& cfg) {
  return cfg.backend == Backend::kSsl ? make_ssl_rig(cfg) : make_camera_rig(cfg);
}

SessionResult run_session(const SessionConfig& cfg_in, const std::atomic<bool>& stop,
                          const std::function<void(const cv::Mat&)>& on_frame) {
  SessionConfig cfg = cfg_in;
  if (cfg.robots.empty()) throw ConfigError(fmt::format("{}: robot: a session needs at least one [[robot]]", cfg.source_name));
  validate_session(cfg);
  cfg.game = session_game(cfg);
  validate(cfg.game.game);
  // the robots drive at the game's speeds: a game faster than the rig may go
  // is refused, not silently slowed (a different game from the one learned)
  for (const RobotSpec& r : cfg.robots) {
    const double v = cfg.game.game.sim.limits(r.role).max_speed_mm_s;
    if (v > cfg.max_speed_mm_s * (1 + 1e-12))
      throw ConfigError(fmt::format(
          "{}: session.max_speed_mm_s: the game's {}.max_speed_mm_s is {} mm/s, faster than this rig's robots may "
          "drive ({} mm/s): play the rig's game (the key game, e.g. game = \"nxt.toml\" or \"ssl.toml\"; "
          "docs/ROBOTS.md) or raise session.max_speed_mm_s to what the robots can do",
          cfg.source_name, to_string(r.role), v, cfg.max_speed_mm_s));
  }
  if (cfg.game.game.randomize.any())
    throw ConfigError(fmt::format("{}: randomize: the game draws its dynamics per trial (randomize.* ranges), but a "
                                  "rig plays its own: train with the ranges, play the rig's game without them",
                                  cfg.source_name));
  return Session(cfg, stop, on_frame).run();
}

}  // namespace keepout::robot
