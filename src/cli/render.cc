// keepout render: a replay to a GIF, an MP4, one PNG or a folder of PNG frames
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include <fmt/format.h>

#include "cli.h"
#include "keepout/render.h"

extern char** environ;

namespace keepout::cli {

namespace {

struct RenderArgs {
  std::string replay;
  std::string out;
  double fps = 25.0;
  double scale = 0.25;
  int trial = -1;
  int trail = 60;
};

bool has_command(const char* name) {
  const char* path = std::getenv("PATH");
  for (std::string_view p = path ? path : "/usr/bin:/bin"; !p.empty();) {
    const auto colon = p.find(':');
    const std::string dir(p.substr(0, colon));
    if (access((dir + "/" + name).c_str(), X_OK) == 0) return true;
    if (colon == std::string_view::npos) break;
    p.remove_prefix(colon + 1);
  }
  return false;
}

// frames go to ffmpeg's stdin as raw RGBA
class Ffmpeg {
 public:
  Ffmpeg(const std::string& out, int w, int h, double fps) {
    if (!has_command("ffmpeg"))
      throw std::runtime_error("rendering GIF or MP4 needs the ffmpeg command: apt-get install ffmpeg "
                               "(or write PNG frames: -o folder/)");
    const std::string ext = std::filesystem::path(out).extension().string();
    tmp_ = out + ".partial" + ext;
    out_ = out;
    std::vector<std::string> args = {"ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pixel_format", "rgba",
                                     "-video_size", fmt::format("{}x{}", w, h), "-framerate", fmt::format("{}", fps),
                                     "-i", "-"};
    if (ext == ".gif") {
      args.insert(args.end(), {"-filter_complex", "split[a][b];[a]palettegen=max_colors=64[p];[b][p]paletteuse"});
    } else {
      args.insert(args.end(), {"-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p"});
    }
    args.push_back(tmp_);
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("render: cannot make a pipe to ffmpeg");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[0], 0);
    posix_spawn_file_actions_addclose(&fa, fds[1]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawnp(&pid_, "ffmpeg", &fa, nullptr, argv.data(), environ) != 0)
      throw std::runtime_error("render: cannot start ffmpeg");
    posix_spawn_file_actions_destroy(&fa);
    close(fds[0]);
    pipe_ = fdopen(fds[1], "wb");
  }
  ~Ffmpeg() {
    if (pipe_ != nullptr) finish(false);
  }
  void frame(const Canvas& c) {
    if (std::fwrite(c.pixels().data(), 1, c.pixels().size(), pipe_) != c.pixels().size())
      throw std::runtime_error("render: ffmpeg stopped reading frames");
  }
  void finish(bool keep = true) {
    std::fclose(pipe_);
    pipe_ = nullptr;
    int status = 0;
    waitpid(pid_, &status, 0);
    if (!keep || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::filesystem::remove(tmp_);
      if (keep) throw std::runtime_error(fmt::format("render: ffmpeg failed writing {}", out_));
      return;
    }
    std::filesystem::rename(tmp_, out_);
  }

 private:
  std::string out_, tmp_;
  pid_t pid_ = 0;
  std::FILE* pipe_ = nullptr;
};

int render(const RenderArgs& a) {
  const Replay replay = read_replay(a.replay);
  for (const auto& w : replay.warnings) fmt::print(stderr, "keepout render: warning: {}\n", w);
  RenderOptions o;
  o.px_per_mm = a.scale;
  Canvas canvas(canvas_width(replay.sim, o), canvas_height(replay.sim, o));
  std::vector<std::size_t> trials;
  for (std::size_t i = 0; i < replay.trials.size(); ++i)
    if (a.trial < 0 || replay.trials[i].index == a.trial) trials.push_back(i);
  if (trials.empty()) throw std::runtime_error(fmt::format("{}: no trial {}", a.replay, a.trial));
  const auto step = static_cast<std::size_t>(std::max(1L, std::lround(1.0 / (a.fps * replay.sim.tick_s))));

  const std::filesystem::path out(a.out);
  const std::string ext = out.extension().string();
  int frames = 0;
  if (ext == ".png") {  // one picture: the last frame of the (first) chosen trial
    const std::size_t t = trials.front();
    draw(replay_scene(replay, t, replay.trials[t].frames.size() - 1, a.trail), o, canvas);
    write_png(canvas, a.out);
    frames = 1;
  } else if (ext == ".gif" || ext == ".mp4") {
    Ffmpeg ff(a.out, canvas.width(), canvas.height(), a.fps);
    for (std::size_t t : trials)
      for (std::size_t f = 0; f < replay.trials[t].frames.size(); f += step, ++frames) {
        draw(replay_scene(replay, t, f, a.trail), o, canvas);
        ff.frame(canvas);
      }
    ff.finish();
  } else if (ext.empty()) {  // a folder of frames
    std::filesystem::create_directories(out);
    for (std::size_t t : trials)
      for (std::size_t f = 0; f < replay.trials[t].frames.size(); f += step, ++frames) {
        draw(replay_scene(replay, t, f, a.trail), o, canvas);
        write_png(canvas, (out / fmt::format("frame_{:05}.png", frames)).string());
      }
  } else {
    throw std::invalid_argument(fmt::format("render: {}: write .gif, .mp4, .png or a folder", a.out));
  }
  fmt::print("wrote {} ({} frame{}, {} x {} pixels)\n", a.out, frames, frames == 1 ? "" : "s", canvas.width(),
             canvas.height());
  return 0;
}

}  // namespace

Action add_render(CLI::App& app) {
  auto* sub = app.add_subcommand("render", "draw a replay (from keepout play --record) to GIF, MP4 or PNG");
  auto args = std::make_shared<RenderArgs>();
  sub->add_option("replay", args->replay, "the replay, JSON lines")->required();
  sub->add_option("-o,--output", args->out, "out.gif, out.mp4 (ffmpeg), out.png (last frame) or a folder")->required();
  sub->add_option("--fps", args->fps, "frames per second of simulated time")->check(CLI::Range(1.0, 100.0))->capture_default_str();
  sub->add_option("--scale", args->scale, "pixels per millimetre")->check(CLI::Range(0.05, 2.0))->capture_default_str();
  sub->add_option("--trial", args->trial, "only this trial (default: all)");
  sub->add_option("--trail", args->trail, "ticks of trail behind each robot")->capture_default_str();
  return [sub, args]() { return sub->parsed() ? render(*args) : -1; };
}

}  // namespace keepout::cli
