// libFuzzer: a results database file, opened as keepout export and plot open
// it (read-only) and then read as they read it: every exported table
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "keepout/experiment.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/keepout-fuzz-store-" + std::to_string(::getpid()) + ".db";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    keepout::ResultStore store(path, keepout::StoreAccess::kRead);
    for (const auto& [name, table] : keepout::kExportTableNames) {
      std::ostringstream csv;
      store.export_csv(table, csv);
    }
    (void)store.first_experiment();
    (void)store.finished(1);
  } catch (const std::runtime_error&) {
  }
  std::remove(path.c_str());
  return 0;
}
