#!/usr/bin/env bash
# The main job at demo scale: Table 1 of the report (configs/table1.toml --quick)
# in the report's game (configs/report.toml, docs/MODEL.md), every pairing under
# both protocols, printed beside the report's figures.
set -euo pipefail
bin=${1:-build/release/keepout}
db=results/table1.report.quick.db
rm -f "$db" "$db-wal" "$db-shm"
"$bin" experiment configs/table1.toml --config configs/report.toml --quick --db "$db"
