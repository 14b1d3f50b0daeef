// files: outputs written atomically (or through, to devices and FIFOs) and inputs
// read with a bound. Part of the experiment module.
#pragma once

#include <cstddef>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>

namespace keepout {

// --- files -------------------------------------------------------------------

// Where an output named `path` is written. Symbolic links are followed to the
// file they name. A regular file (or a new one) is written to a temporary
// beside it and renamed over it; anything else that exists (a device such as
// /dev/null or /dev/full, a FIFO, a terminal) is written through, as a shell
// redirection would, and never replaced. A directory is refused.
struct OutputTarget {
  std::string path;      // the file that is finally written (links resolved)
  bool through = false;  // write straight into it: it is not a regular file
};
OutputTarget output_target(const std::string& path);
// a name beside `path` for its temporary, distinct for every call in every
// process (pid and a counter), ending in `ext` (".png" for tools that choose a
// format by the name)
std::string temporary_beside(const std::string& path, std::string_view ext = "");
// fsync `tmp`, rename it to `path` and fsync the directory; throws naming both
void publish(const std::string& tmp, const std::string& path);

// The whole of a file that keepout reads (a config, a checkpoint): errors
// name the file and say what it is not ("is a directory, not a config file"),
// why it cannot be read, or that it is larger than max_bytes.
std::string read_input_file(const std::string& path, std::string_view what, std::size_t max_bytes);
// one line of a stream of lines (a replay, JSON lines on stdin), without its
// newline; false at the end. A line longer than max_bytes is refused, naming
// `where`, before it is all held in memory; or, given too_long, skipped to its
// end (line then empty, *too_long true) so that a stream can go on.
bool read_bounded_line(std::istream& in, std::string& line, std::size_t max_bytes, std::string_view where,
                       bool* too_long = nullptr);
// Refuses, before anything is allocated, a size that cannot fit: throws
// std::invalid_argument "WHAT would need N GiB; this machine has M GiB" when
// `bytes` is more than the machine's physical memory
void check_memory(double bytes, std::string_view what);
inline constexpr std::size_t kMaxLineBytes = std::size_t{16} << 20;        // 16 MiB
inline constexpr std::size_t kMaxConfigBytes = std::size_t{16} << 20;      // 16 MiB
inline constexpr std::size_t kMaxCheckpointBytes = std::size_t{4} << 30;  // 4 GiB

// A file that appears under its name only when commit() succeeds: it is
// written to a temporary beside it and renamed, so an interrupted run never
// leaves a half-written file under the real name (see OutputTarget for links
// and special files). Errors name the file and the system's reason.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();  // removes the temporary unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream() { return out_; }
  // flush and fsync, so that only the rename is left; commit() does it if not done
  void prepare();
  void commit();  // prepare, rename; throws std::runtime_error naming the file

 private:
  std::string path_;  // as given, for messages
  OutputTarget target_;
  std::string tmp_;   // empty when writing through
  std::ofstream out_;
  bool prepared_ = false;
  bool committed_ = false;
};

}  // namespace keepout
