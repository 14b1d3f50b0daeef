// keepout render: a replay to a GIF, an MP4, one PNG or a folder of PNG frames
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <algorithm>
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
    out_ = out;
    const OutputTarget target = output_target(out);
    final_ = target.path;
    // ffmpeg chooses the format by the name's extension: the temporary keeps it;
    // a device or FIFO is written through with the format named
    tmp_ = target.through ? target.path : temporary_beside(target.path, ext);
    through_ = target.through;
    std::vector<std::string> args = {"ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pixel_format", "rgba",
                                     "-video_size", fmt::format("{}x{}", w, h), "-framerate", fmt::format("{}", fps),
                                     "-i", "-"};
    if (ext == ".gif") {
      args.insert(args.end(), {"-filter_complex", "split[a][b];[a]palettegen=max_colors=64[p];[b][p]paletteuse"});
    } else {
      args.insert(args.end(), {"-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p"});
    }
    if (through_) args.insert(args.end(), {"-f", ext == ".gif" ? "gif" : "mp4"});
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
      if (!through_) std::filesystem::remove(tmp_);
      if (keep) throw std::runtime_error(fmt::format("render: ffmpeg failed writing {}", out_));
      return;
    }
    if (!through_) publish(tmp_, final_);
  }

 private:
  std::string out_, final_, tmp_;
  bool through_ = false;
  pid_t pid_ = 0;
  std::FILE* pipe_ = nullptr;
};

bool is_frame_name(const std::string& name) {
  return name.size() == 15 && name.starts_with("frame_") && name.ends_with(".png") &&
         std::all_of(name.begin() + 6, name.begin() + 11, [](char c) { return c >= '0' && c <= '9'; });
}

// the frames drawn of a trial of n ticks: every step-th, and always the last,
// which shows how the trial ended (stepping alone could skip it)
std::vector<std::size_t> frames_of(std::size_t n, std::size_t step) {
  std::vector<std::size_t> out;
  for (std::size_t f = 0; f < n; f += step) out.push_back(f);
  if (n > 0 && out.back() != n - 1) out.push_back(n - 1);
  return out;
}

// A folder of frames, frame_00000.png on: drawn into a folder beside it and
// moved in only when all are written, replacing the frames of an earlier
// render (whose extra frames would otherwise outlive it); other files stay.
int write_frames(const Replay& replay, const std::vector<std::size_t>& trials, std::size_t step, int trail,
                 const RenderOptions& o, Canvas& canvas, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  if (fs::exists(out) && !fs::is_directory(out))
    throw std::runtime_error(fmt::format("{}: exists and is not a folder for frames", out.string()));
  // "frames/" names the folder frames: its temporary goes beside it, not inside
  fs::path folder = fs::absolute(out).lexically_normal();
  if (folder.filename().empty()) folder = folder.parent_path();
  fs::create_directories(folder.parent_path());
  const fs::path tmp = temporary_beside(folder.string());
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  } cleanup{tmp};
  fs::create_directory(tmp);
  int frames = 0;
  for (std::size_t t : trials)
    for (std::size_t f : frames_of(replay.trials[t].frames.size(), step)) {
      draw(replay_scene(replay, t, f, trail), o, canvas);
      write_png(canvas, (tmp / fmt::format("frame_{:05}.png", frames++)).string());
    }
  fs::create_directories(folder);
  for (const auto& e : fs::directory_iterator(folder))
    if (e.is_regular_file() && is_frame_name(e.path().filename().string())) fs::remove(e.path());
  for (const auto& e : fs::directory_iterator(tmp)) fs::rename(e.path(), folder / e.path().filename());
  return frames;
}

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
  if (ext == ".png") {  // one picture: the last frame of the last chosen trial, where the replay ends
    const std::size_t t = trials.back();
    draw(replay_scene(replay, t, replay.trials[t].frames.size() - 1, a.trail), o, canvas);
    write_png(canvas, a.out);
    frames = 1;
  } else if (ext == ".gif" || ext == ".mp4") {
    Ffmpeg ff(a.out, canvas.width(), canvas.height(), a.fps);
    for (std::size_t t : trials)
      for (std::size_t f : frames_of(replay.trials[t].frames.size(), step)) {
        draw(replay_scene(replay, t, f, a.trail), o, canvas);
        ff.frame(canvas);
        ++frames;
      }
    ff.finish();
  } else if (ext.empty()) {  // a folder of frames
    frames = write_frames(replay, trials, step, a.trail, o, canvas, out);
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
