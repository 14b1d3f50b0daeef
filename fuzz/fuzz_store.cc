// libFuzzer: a results database file, opened as keepout export and plot open
// it (read-only) and then read as export reads it
#include <sqlite3.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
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
    for (const char* sql : {"SELECT * FROM experiments", "SELECT * FROM cells", "SELECT * FROM runs",
                            "SELECT * FROM blocks"}) {
      sqlite3_stmt* st = nullptr;
      if (sqlite3_prepare_v2(store.handle(), sql, -1, &st, nullptr) == SQLITE_OK)
        while (sqlite3_step(st) == SQLITE_ROW)
          for (int c = 0; c < sqlite3_column_count(st); ++c) (void)sqlite3_column_text(st, c);
      sqlite3_finalize(st);
    }
    (void)store.finished(1);
  } catch (const std::runtime_error&) {
  }
  std::remove(path.c_str());
  return 0;
}
