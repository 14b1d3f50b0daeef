// keepout track (the overhead camera's tracker on its own) and keepout robot
// (the closed loop on robots); both need OpenCV, docs/ROBOTS.md
#include <algorithm>
#include <atomic>
#include <cmath>
#include <optional>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "cli.h"

#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>

#include "keepout/robot_loop.h"
#include "keepout/stats.h"
#include "keepout/vision.h"

namespace keepout::cli {

namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};  // the signal that set g_stop (0: the window's q)
extern "C" void on_signal(int sig) {
  g_signal = sig;
  g_stop = true;
}

// the exit status of a session stopped early: 128 + the signal, as a shell
// reports a process a signal ended (130 SIGINT, 143 SIGTERM); 1 for the window's q
int stopped_status() { return g_signal != 0 ? 128 + g_signal : 1; }
std::string stopped_by() {
  return g_signal == SIGINT ? "SIGINT" : g_signal == SIGTERM ? "SIGTERM" : g_signal != 0 ? "a signal" : "q in the window";
}

// --show needs a display: OpenCV's window (Qt) aborts the process without one
// (exit 134), so say so first, before a camera opens or a motor turns (exit 2).
// QT_QPA_PLATFORM set (offscreen, vnc, ...) is Qt's own choice, trusted
void check_display(std::string_view command) {
  if (std::getenv("QT_QPA_PLATFORM") != nullptr) return;
  if (std::getenv("DISPLAY") == nullptr && std::getenv("WAYLAND_DISPLAY") == nullptr)
    throw std::invalid_argument(fmt::format(
        "{} --show: no display to show the window on (DISPLAY and WAYLAND_DISPLAY are unset); run it where there "
        "is a screen, or without --show (--overlay DIR writes every frame with its overlay as PNG instead)",
        command));
}

struct TrackArgs {
  std::string source, config, overlay_dir, make_synthetic, write_markers;
  std::vector<int> markers;
  double fps = 25.0, seconds = 10.0;
  long frames = 0;
  bool show = false, json = false;
};

// a synthetic sequence on disk: frames and the truth beside them
int make_synthetic(const TrackArgs& a) {
  namespace fs = std::filesystem;
  fs::create_directories(a.make_synthetic);
  const SimConfig sim;
  vision::CameraConfig cam;
  vision::SyntheticCamera camera(cam, sim.arena_width_mm, sim.arena_height_mm);
  const auto frames = vision::random_drive(a.seconds, a.fps, 2, 10, 1);
  const fs::path truth_path = fs::path(a.make_synthetic) / "truth.jsonl";
  {
    AtomicFile file(truth_path.string());
    std::ostream& truth = file.stream();
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const cv::Mat img = camera.render(frames[i].markers, frames[i].t_s);
      const std::string name = fmt::format("frame_{:05d}.png", i);
      if (!cv::imwrite((fs::path(a.make_synthetic) / name).string(), img))
        throw std::runtime_error(fmt::format("{}: cannot write {}", a.make_synthetic, name));
      nlohmann::json robots = nlohmann::json::array();
      for (std::size_t k = 0; k < frames[i].markers.size(); ++k) {
        const auto& m = frames[i].markers[k];
        robots.push_back({{"marker", m.id},
                          {"x", m.pos.x},
                          {"y", m.pos.y},
                          {"vx", frames[i].velocities[k].x},
                          {"vy", frames[i].velocities[k].y},
                          {"heading", m.heading}});
      }
      truth << nlohmann::json{{"frame", name}, {"t", frames[i].t_s}, {"robots", robots}}.dump() << "\n";
    }
    file.commit();
  }
  fmt::print("wrote {} frames of 2 simulated robots (markers 10, 11) at {} frames/s to {}, truth in truth.jsonl\n",
             frames.size(), a.fps, a.make_synthetic);
  return 0;
}

// printable markers: the corner markers 0-3 and robot markers 10-17
int write_markers(const std::string& dir) {
  std::filesystem::create_directories(dir);
  std::vector<int> ids = {0, 1, 2, 3};
  for (int i = 10; i < 18; ++i) ids.push_back(i);
  for (int id : ids) {
    const std::string path = (std::filesystem::path(dir) / fmt::format("marker_{:02d}.png", id)).string();
    if (!cv::imwrite(path, vision::printable_marker(id, 600, 100)))
      throw std::runtime_error(fmt::format("{}: cannot write", path));
  }
  fmt::print("wrote {} markers (4x4 dictionary, 600 px and a 100 px white margin, the id in small print) to {}: print the black square "
             "at the side configured (camera.marker_mm, 120 mm by default; corner markers 160 mm)\n",
             ids.size(), dir);
  return 0;
}

int run_track(const TrackArgs& a) {
  if (!a.write_markers.empty()) return write_markers(a.write_markers);
  if (!a.make_synthetic.empty()) return make_synthetic(a);
  if (a.source.empty()) throw std::invalid_argument("keepout track: --source is needed (a camera index, a video, a folder)");
  if (a.show) check_display("track");
  robot::SessionConfig s;
  if (!a.config.empty()) s = robot::read_session(a.config);
  std::vector<int> markers = a.markers;
  if (markers.empty())
    for (const auto& r : s.robots) markers.push_back(r.marker);
  if (markers.empty()) markers = {10, 11};
  const std::array<Vec2, 4> corners_mm = robot::corner_marker_positions(s);
  vision::FieldCalibration cal = robot::pixel_calibration(s);
  auto source = vision::open_source(a.source, a.fps);
  vision::Tracker tracker(s.tracker, markers);
  if (!a.overlay_dir.empty()) std::filesystem::create_directories(a.overlay_dir);
  cv::Mat frame;
  double t = 0;
  long n = 0;
  std::vector<long> seen_count(markers.size(), 0), lost_count(markers.size(), 0);
  while (!g_stop && (a.frames == 0 || n < a.frames) && source->next(frame, t)) {
    const auto seen = vision::detect_markers(frame);
    if (!cal.valid())
      if (auto c = vision::FieldCalibration::from_markers(seen, s.corner_markers, corners_mm)) cal = *c;
    ++n;
    if (!cal.valid()) {
      if (a.json) fmt::print("{}\n", nlohmann::json{{"t", t}, {"calibrated", false}, {"markers_seen", seen.size()}}.dump());
      continue;
    }
    tracker.update(t, seen, cal);
    nlohmann::json robots = nlohmann::json::array();
    for (std::size_t i = 0; i < markers.size(); ++i) {
      const auto& st = tracker.tracks()[i];
      for (const auto& d : seen) seen_count[i] += d.id == markers[i];
      lost_count[i] += st.status == vision::TrackState::Status::kLost;
      robots.push_back({{"marker", markers[i]},
                        {"status", std::string(vision::to_string(st.status))},
                        {"x", std::round(st.pos.x * 10) / 10},
                        {"y", std::round(st.pos.y * 10) / 10},
                        {"vx", std::round(st.vel.x)},
                        {"vy", std::round(st.vel.y)},
                        {"heading", std::round(st.heading * 1000) / 1000}});
    }
    if (a.json) fmt::print("{}\n", nlohmann::json{{"t", t}, {"robots", robots}}.dump());
    if (a.show || !a.overlay_dir.empty()) {
      const cv::Mat o = vision::overlay(frame, seen, tracker, cal);
      if (!a.overlay_dir.empty())
        cv::imwrite((std::filesystem::path(a.overlay_dir) / fmt::format("overlay_{:05d}.png", n - 1)).string(), o);
      if (a.show) {
        cv::imshow("keepout track", o);
        if ((cv::waitKey(1) & 0xff) == 'q') break;
      }
    }
  }
  if (!cal.valid())
    throw std::runtime_error(fmt::format("{}: the four corner markers {}, {}, {}, {} were never all seen in {} frames; "
                                         "give calibration.pixel_corners in --config instead",
                                         source->name(), s.corner_markers[0], s.corner_markers[1], s.corner_markers[2],
                                         s.corner_markers[3], n));
  if (!a.json) {
    fmt::print("{} frames from {}\n{:>8} {:>10} {:>12}\n", n, source->name(), "marker", "seen", "lost frames");
    for (std::size_t i = 0; i < markers.size(); ++i)
      fmt::print("{:>8} {:>9.1f}% {:>12}\n", markers[i], n ? 100.0 * seen_count[i] / n : 0.0, lost_count[i]);
  }
  return 0;
}

// every checkpoint the session's robots play, against the game they play it
// in: the keys that differ, as a warning, or with strict an error (exit 2)
void check_games(std::string_view command, const robot::SessionConfig& s, bool strict) {
  const Config here = robot::session_game(s);
  std::vector<std::string> done;
  for (const robot::RobotSpec& r : s.robots) {
    if (!r.agent.starts_with("ckpt:")) continue;
    const std::string path = r.agent.substr(5);
    if (std::find(done.begin(), done.end(), path) != done.end()) continue;
    done.push_back(path);
    const Checkpoint c = read_checkpoint(path);
    const std::string game = s.game_file.empty() ? "the default game" : s.game_file;
    std::string why;
    if (c.game().empty()) {
      why = fmt::format("{}: saved without the game it was trained in (a checkpoint older than format 5): it "
                        "cannot be checked against {}", path, game);
    } else {
      const std::vector<std::string> diff = game_differences(c.game(), here);
      if (diff.empty()) continue;
      why = fmt::format("{}: trained in another game than {} plays ({}): {}", path, s.source_name, game,
                        fmt::join(diff, "; "));
    }
    if (strict) throw ConfigError(why + " (--strict)");
    fmt::print(stderr, "keepout {}: warning: {}\n", command, why);
  }
}

struct RobotArgs {
  std::string config, log, overlay_dir;
  std::vector<std::string> sets;
  int trials = 0;
  bool show = false;
  bool dump = false;
  bool strict = false;
};

int run_robot(const RobotArgs& a) {
  robot::SessionConfig s = robot::read_session(a.config, a.sets);
  if (a.trials > 0) s.trials = a.trials;
  if (!a.log.empty()) s.log = a.log;
  if (a.dump) {
    fmt::print("{}", robot::dump_session(s));
    return 0;
  }
  check_games("robot", s, a.strict);
  if (a.show) check_display("robot");
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::function<void(const cv::Mat&)> show;
  if (!a.overlay_dir.empty()) std::filesystem::create_directories(a.overlay_dir);
  auto frame_no = std::make_shared<long>(0);
  if (a.show || !a.overlay_dir.empty())
    show = [&a, frame_no](const cv::Mat& m) {
      if (!a.overlay_dir.empty()) {
        const auto path = std::filesystem::path(a.overlay_dir) / fmt::format("frame_{:06d}.png", (*frame_no)++);
        if (!cv::imwrite(path.string(), m)) throw std::runtime_error(fmt::format("{}: cannot write", path.string()));
      }
      if (a.show) {
        cv::imshow("keepout robot", m);
        if ((cv::waitKey(1) & 0xff) == 'q') g_stop = true;
      }
    };
  const robot::SessionResult r = robot::run_session(s, g_stop, show);
  fmt::print("{:>6} {:>16} {:>11} {:>10}\n", "trial", "outcome", "duration_s", "decisions");
  for (std::size_t i = 0; i < r.trials.size(); ++i) {
    const auto& t = r.trials[i];
    if (t.aborted)
      fmt::print("{:>6} {:>16}  {}\n", i + 1, "aborted", t.why);
    else
      fmt::print("{:>6} {:>16} {:>11.2f} {:>10}\n", i + 1, to_string(t.outcome), t.duration_s, t.decisions);
  }
  const bool ssl = s.backend == robot::Backend::kSsl;
  fmt::print("attacker wins {} of {} finished trials ({} aborted); {} {}; {:.0f} {}/s\n", r.attacker_wins,
             r.attacker_wins + r.defender_wins, r.aborted, r.telegrams,
             !ssl ? "telegrams to the bricks"
             : s.ssl.commands_protocol == robot::CommandsProtocol::kSimulation
                 ? "RobotControl and SimulatorCommand packets sent"
                 : "grSim packets sent",
             r.frame_rate, ssl ? "detection packets" : "frames");
  fmt::print("a reference robot restarted from its robot {} times (further than drive.leash_mm = {} mm at a decision)\n",
             r.guide_resets, s.drive.leash_mm);
  if (std::isfinite(r.tracking_rmse_mm))
    fmt::print("on the simulated world: tracking error {:.1f} mm and {:.0f} mm/s (RMSE), a detection {:.2f} ms old "
               "when read\n", r.tracking_rmse_mm, r.velocity_rmse_mm_s, r.latency_ms);
  if (ssl && (r.vision_refused_frames > 0 || r.vision_left_out_robots > 0 || r.vision_resyncs > 0))
    fmt::print("vision input refused: {} datagrams and frames (other senders, implausible frames, another field), "
               "{} robots left out (off the field, or where they cannot have got to); the clock followed a jumped "
               "sender {} times (the log's input_refused lines say why)\n",
               r.vision_refused_frames, r.vision_left_out_robots, r.vision_resyncs);
  if (ssl && s.ssl.commands_protocol == robot::CommandsProtocol::kSimulation)
    fmt::print("the simulation protocol: feedback of {} robot commands came back; {} simulator errors{}\n",
               r.simulator_feedback, r.simulator_errors,
               r.simulator_errors > 0 ? fmt::format(" (the last: {})", r.simulator_error) : "");
  const std::string saved = s.save.empty() || !s.learn ? "" : fmt::format(" (checkpoints saved in {})", s.save);
  if (!r.failure.empty()) {
    // the log or the checkpoints could not be written: what was played is
    // above (and in whatever of the log was written), but the session failed
    fmt::print(stderr, "keepout robot: {} (after {} of {} trials; every motor was stopped)\n", r.failure,
               r.trials.size(), s.trials);
    return 1;
  }
  if (g_stop) {
    fmt::print("stopped by {} after {} of {} trials: every motor was stopped{}\n", stopped_by(), r.trials.size(),
               s.trials, saved);
    return stopped_status();
  }
  if (!r.trials.empty() && r.trials.back().source_ended) {
    // the source ended before the session did: what was finished is kept
    // (the log, the learners' checkpoints), but the session is not complete
    fmt::print(stderr, "keepout robot: {} after {} of {} trials: the session ended early{}\n", r.trials.back().why,
               r.trials.size() - 1, s.trials, saved);
    return 1;
  }
  return 0;
}

struct TransferArgs {
  std::string config, attacker, defender, log;
  std::vector<std::string> sets;
  int trials = 100;
  std::int64_t sim_trials = 0;  // 0: ten times the robot's
  std::uint64_t seed = 1;
  bool json = false, strict = false;
};

nlohmann::ordered_json world_json(std::int64_t wins, std::int64_t trials) {
  const Interval ci = wilson(wins, trials);
  return {{"trials", trials},
          {"attacker_wins", wins},
          {"attacker_wins_fraction", trials > 0 ? static_cast<double>(wins) / static_cast<double>(trials) : 0.0},
          {"attacker_wins_ci95", {ci.lo, ci.hi}}};
}

// the same pairing on the rig and in the simulator, in the rig's game: the
// rig's N trials, and the simulator's in sessions of N trials each (seeds S,
// S + 1, ...), so that learners that learn online learn as long in both
int run_transfer(const TransferArgs& a) {
  robot::SessionConfig s = robot::read_session(a.config, a.sets);
  s.trials = a.trials;
  s.game.experiment.seed = static_cast<std::int64_t>(a.seed);
  if (!a.log.empty()) s.log = a.log;
  for (robot::RobotSpec& r : s.robots) {
    const std::string& agent = r.role == Role::kAttacker ? a.attacker : a.defender;
    if (!agent.empty()) r.agent = agent;
  }
  robot::validate_session(s);
  // each robot's agent; a team's names, as the summary shows them ("grawolf", or "grawolf,heuristic")
  std::vector<std::string> agents;
  std::string attacker, defender;
  for (const robot::RobotSpec& r : s.robots) {
    agents.push_back(r.agent);
    std::string& team = r.role == Role::kAttacker ? attacker : defender;
    if (team.empty() || !(team == r.agent || team.ends_with("," + r.agent))) team += (team.empty() ? "" : ",") + r.agent;
  }
  if (attacker.empty()) attacker = "-";
  if (defender.empty()) defender = "-";
  check_games("transfer", s, a.strict);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const robot::SessionResult rig = robot::run_session(s, g_stop);
  if (g_stop) {
    fmt::print(stderr, "keepout transfer: stopped by {} after {} of {} trials on the rig (every motor was stopped): "
               "nothing compared\n", stopped_by(), rig.trials.size(), a.trials);
    return stopped_status();
  }
  if (!rig.failure.empty()) throw std::runtime_error(rig.failure + ": nothing compared");
  const std::int64_t robot_trials = rig.attacker_wins + rig.defender_wins;
  if (robot_trials == 0) throw std::runtime_error(fmt::format("{}: the rig finished no trial ({} aborted)", a.config, rig.aborted));

  // the simulator: the rig's game and agents, the same session length
  const Config game = robot::session_game(s);
  const std::int64_t sim_trials = a.sim_trials > 0 ? a.sim_trials : 10 * static_cast<std::int64_t>(a.trials);
  WinTable sim;
  std::vector<bool> sim_first;  // the first session's outcomes (attacker won), trial by trial
  for (std::uint64_t session = 0; sim.trials < sim_trials; ++session) {
    Match m(game, agents, a.seed + session, s.learn);
    std::optional<FrozenPlay> frozen;  // session.learn = false: every learner frozen, a fresh one too
    if (!s.learn) frozen.emplace(m.agents);
    for (int i = 0; i < a.trials && sim.trials < sim_trials; ++i) {
      const TrialResult& t = m.run();
      sim.add(t);
      if (session == 0) sim_first.push_back(t.outcome == Outcome::kAttackerWins);
    }
  }
  // paired: the simulator's first session starts its trials where the rig's
  // started theirs (the same seed), so trial k of each can be compared
  PairedOutcomes pair;  // a: the rig, b: the simulator
  for (std::size_t k = 0; k < rig.trials.size() && k < sim_first.size(); ++k)
    if (!rig.trials[k].aborted) pair.add(rig.trials[k].outcome == Outcome::kAttackerWins, sim_first[k]);
  const double paired_gap = pair.gap();
  const Interval paired_ci = pair.gap_interval();

  const double p_robot = static_cast<double>(rig.attacker_wins) / static_cast<double>(robot_trials);
  const double p_sim = sim.fraction(sim.attacker_wins);
  const Interval gap = difference_interval(rig.attacker_wins, robot_trials, sim.attacker_wins, sim.trials);
  const bool ssl = s.backend == robot::Backend::kSsl;
  const std::string rig_name =
      ssl ? fmt::format("ssl, {}", name_in(robot::kSslWorldNames, s.ssl.world)) : fmt::format("nxt, camera {}", s.source);
  if (a.json) {
    nlohmann::ordered_json out = {{"config", a.config},
                                  {"rig", rig_name},
                                  {"game", s.game_file.empty() ? "(the defaults)" : s.game_file},
                                  {"attacker", attacker},
                                  {"defender", defender},
                                  {"seed", a.seed},
                                  {"learn", s.learn}};
    out["sim"] = world_json(sim.attacker_wins, sim.trials);
    out["robot"] = world_json(rig.attacker_wins, robot_trials);
    out["robot"]["aborted"] = rig.aborted;
    out["robot"]["guide_resets"] = rig.guide_resets;
    out["robot"]["vision_refused_frames"] = rig.vision_refused_frames;
    if (std::isfinite(rig.tracking_rmse_mm)) {
      out["robot"]["tracking_rmse_mm"] = rig.tracking_rmse_mm;
      out["robot"]["velocity_rmse_mm_s"] = rig.velocity_rmse_mm_s;
    }
    out["gap"] = p_robot - p_sim;
    out["gap_ci95"] = {gap.lo, gap.hi};
    out["paired"] = {{"trials", pair.n},
                     {"agree", pair.agree},
                     {"robot_won_sim_lost", pair.a_only},
                     {"sim_won_robot_lost", pair.b_only},
                     {"gap", paired_gap},
                     {"gap_ci95", {paired_ci.lo, paired_ci.hi}}};
    fmt::print("{}\n", out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace));
  } else {
    fmt::print("keepout transfer: attacker {} v defender {} on {} ({}), game {}, seed {}{}\n\n", attacker, defender,
               a.config, rig_name, s.game_file.empty() ? "(the defaults)" : s.game_file, a.seed,
               s.learn ? ", learning online" : ", frozen");
    fmt::print("{:<24} {:>8} {:>14} {:>9}  {}\n", "world", "trials", "attacker wins", "fraction", "95% interval");
    const Interval ri = wilson(rig.attacker_wins, robot_trials), si = wilson(sim.attacker_wins, sim.trials);
    fmt::print("{:<24} {:>8} {:>14} {:>9.3f}  [{:.3f}, {:.3f}] (Wilson){}\n", "robot", robot_trials, rig.attacker_wins,
               p_robot, ri.lo, ri.hi, rig.aborted ? fmt::format("; {} aborted, not counted", rig.aborted) : "");
    fmt::print("{:<24} {:>8} {:>14} {:>9.3f}  [{:.3f}, {:.3f}] (Wilson)\n", "simulator", sim.trials, sim.attacker_wins,
               p_sim, si.lo, si.hi);
    fmt::print("{:<24} {:>8} {:>14} {:>+9.3f}  [{:+.3f}, {:+.3f}] (Newcombe)\n", "gap (robot - simulator)", "", "",
               p_robot - p_sim, gap.lo, gap.hi);
    if (std::isfinite(rig.tracking_rmse_mm))
      fmt::print("\nthe rig's tracks against the simulated world's truth: {:.1f} mm, {:.0f} mm/s (RMSE)",
                 rig.tracking_rmse_mm, rig.velocity_rmse_mm_s);
    fmt::print("\nthe same {} starts (the simulator's first session, seed {}): outcomes agree in {}; the robots' "
               "attacker won {} the simulator's lost, lost {} it won: paired gap {:+.3f} [{:+.3f}, {:+.3f}]\n",
               pair.n, a.seed, pair.agree, pair.a_only, pair.b_only, paired_gap, paired_ci.lo, paired_ci.hi);
  }
  return rig.trials.empty() || !rig.trials.back().source_ended ? 0 : 1;
}

}  // namespace

Action add_transfer(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "transfer", "play a pairing on the robots and in the simulator in the rig's game, and print the gap");
  auto a = std::make_shared<TransferArgs>();
  sub->add_option("--config", a->config, "robots.toml: the rig, its robots and the game it plays")->required();
  sub->add_option("--attacker", a->attacker, "the attackers' agent (default: robots.toml's)");
  sub->add_option("--defender", a->defender, "the defenders' agent (default: robots.toml's)");
  sub->add_option("--trials", a->trials, "trials on the rig")->check(CLI::Range(1, 1000000))->capture_default_str();
  sub->add_option("--sim-trials", a->sim_trials, "trials in the simulator (default: ten times --trials)")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{1000000000}));
  sub->add_option("--seed", a->seed, "the rig's session seed; the simulator plays sessions seeded S, S + 1, ...")
      ->capture_default_str();
  sub->add_option("--set", a->sets, "override one key of robots.toml or else of the game config");
  sub->add_option("--log", a->log, "append the rig's JSON lines (every decision, every trial) to this file");
  sub->add_flag("--json", a->json, "print one JSON object: sim, robot, gap");
  sub->add_flag("--strict", a->strict, "refuse (exit 2) a checkpoint trained in another game than the rig's");
  return [sub, a]() {
    if (!sub->parsed()) return -1;
    return run_transfer(*a);
  };
}

Action add_track(CLI::App& app) {
  auto* sub = app.add_subcommand("track", "track the robots' markers in a camera, video or folder of images");
  auto a = std::make_shared<TrackArgs>();
  sub->add_option("--source", a->source, "camera index (0), video file, or folder of images");
  sub->add_option("--config", a->config, "robots.toml: robot markers, calibration, tracker settings");
  sub->add_option("--markers", a->markers, "robot marker ids (default: from --config, else 10,11)")->delimiter(',');
  sub->add_option("--fps", a->fps, "frame rate of a folder of images")->capture_default_str();
  sub->add_option("--frames", a->frames, "stop after this many frames (0: all)");
  sub->add_flag("--show", a->show, "a window with detections and estimates (q quits)");
  sub->add_flag("--json", a->json, "one JSON line per frame: every robot's status, position, velocity, heading");
  sub->add_option("--overlay", a->overlay_dir, "write each frame with its overlay as PNG into this folder");
  sub->add_option("--make-synthetic", a->make_synthetic,
                  "write a synthetic camera sequence (PNG frames and truth.jsonl) into this folder and exit");
  sub->add_option("--seconds", a->seconds, "length of --make-synthetic")->capture_default_str();
  sub->add_option("--write-markers", a->write_markers, "write printable markers (corners 0-3, robots 10-17) as PNG into this folder and exit");
  return [sub, a]() {
    if (!sub->parsed()) return -1;
    return run_track(*a);
  };
}

Action add_robot(CLI::App& app) {
  auto* sub = app.add_subcommand("robot", "the closed loop on robots: camera, tracker, agents, NXT bricks (docs/ROBOTS.md)");
  auto a = std::make_shared<RobotArgs>();
  sub->add_option("--config", a->config, "robots.toml: camera, calibration, bricks, robots and their agents")->required();
  sub->add_option("--set", a->sets,
                  "override one key of robots.toml or else of the game config, e.g. --set session.trials=2 "
                  "--set rules.time_limit_s=20");
  sub->add_flag("--dump", a->dump, "print every key of robots.toml with its effective value, and run nothing");
  sub->add_option("--trials", a->trials, "trials this session (default: session.trials)");
  sub->add_option("--log", a->log, "append JSON lines (every decision, every trial) to this file");
  sub->add_flag("--show", a->show, "a window with the camera's view, detections and estimates (q stops)");
  sub->add_option("--overlay", a->overlay_dir, "write every frame with its overlay as PNG into this folder");
  sub->add_flag("--strict", a->strict, "refuse (exit 2) a checkpoint trained in another game than the rig's");
  return [sub, a]() {
    if (!sub->parsed()) return -1;
    return run_robot(*a);
  };
}

}  // namespace keepout::cli
