#!/usr/bin/env bash
# 1000 instantiate / set parameters / initialise / doStep / FMU state round trip (get, serialise,
# deserialise, set) / terminate / free cycles of every built FMU under valgrind
# --leak-check=full, from the C driver benchmarks/fmu_driver.c.
# PhantomContact and MotionGenerator load a real file every cycle (surface file and a 3000-row
# motion profile, path CSV of 150 poses, so the pose array grows by realloc) and also run their
# error path: a truncated surface file / a motion profile whose time goes back at row 2001 / a
# malformed CSV row after 120 good ones fails exitInitializationMode, then the instance is freed. Prints valgrind's leak and error summary
# per run; exits 1 if any run leaks or errs.
#   benchmarks/valgrind_fmus.sh [CYCLES]      (default 1000)
set -euo pipefail
CYCLES="${1:-1000}"
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(dirname "$HERE")"
PY="${PYTHON:-/work/venv/bin/python}"
[ -x "$PY" ] || PY=python3
command -v valgrind >/dev/null || { echo "valgrind not installed" >&2; exit 2; }

TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
FMI_INC="$("$PY" -c 'import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), "c-code"))')"
cc -O1 -g -Wall -Wextra -Werror -I"$FMI_INC" -o "$TMP/fmu_driver" "$HERE/fmu_driver.c" -ldl

cd "$ROOT"
mapfile -t FMUS < <("$PY" -m robust_cli build --fmi 2)  # the driver speaks FMI 2.0
# A small real surface file, so PhantomContact's load/free path runs every cycle.
"$PY" - "$TMP/flat.hf" <<'PYEOF'
import sys, numpy as np
from robust_core.scene.phantom import HeightField, write_surface_file
write_surface_file(sys.argv[1], HeightField(-0.2, -0.2, 0.01, 0.01, np.full((41, 41), 0.05)))
data = open(sys.argv[1], "rb").read()
open(sys.argv[1] + ".truncated", "wb").write(data[:-8])
PYEOF
# A body-motion profile (3000 rows, periodic) and one whose time goes back at row 2001.
"$PY" - "$TMP/motion.csv" <<'PYEOF'
import sys
from robust_core.scene.body_motion import lujan_table, write_motion_file
write_motion_file(sys.argv[1], lujan_table(-0.01, 2, 3.0))
rows = open(sys.argv[1]).read().splitlines()
rows[2002] = "0.5,0.0"
open(sys.argv[1] + ".backwards", "w").write("\n".join(rows) + "\n")
PYEOF
# A path of reachable poses near the ready posture (1 mm apart along y_B), and a broken copy.
"$PY" - "$TMP/path.csv" <<'PYEOF'
import sys
import numpy as np
from robust_core.geometry.frames import quat_from_R
from robust_core.robot.panda import Q_READY, load_panda
from robust_core.scene.planning import CSV_HEADER
T = load_panda().fk(Q_READY)
q = quat_from_R(T[:3, :3])
rows = [f"{i},0," + ",".join(f"{v:.12g}" for v in (*(T[:3, 3] + [0.0, 1e-3 * i, 0.0]), *q)) for i in range(150)]
open(sys.argv[1], "w").write("\n".join([CSV_HEADER] + rows) + "\n")
rows[120] = rows[120].rsplit(",", 1)[0]  # 8 fields
open(sys.argv[1] + ".malformed", "w").write("\n".join([CSV_HEADER] + rows) + "\n")
PYEOF

run() {  # run NAME SO GUID MODE ARGS...
  local label="$1" so="$2" guid="$3" mode="$4"; shift 4
  echo "== $label: $CYCLES $mode runs under valgrind --leak-check=full"
  if ! valgrind --leak-check=full --show-leak-kinds=definite,indirect,possible \
       --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1 --log-file="$TMP/vg.log" \
       "$TMP/fmu_driver" "$so" "$guid" "$mode" "$CYCLES" "$@" 2>"$TMP/driver.err"; then
    status=1
    echo "   FAILED (valgrind or driver error); driver stderr:"; tail -5 "$TMP/driver.err"
  fi
  grep -E "in use at exit|total heap usage|definitely lost|indirectly lost|possibly lost|still reachable|All heap blocks|ERROR SUMMARY" \
    "$TMP/vg.log" | sed 's/^==[0-9]*== /   /'
}

status=0
for fmu in "${FMUS[@]}"; do
  name="$(basename "$fmu" .fmu)"
  dir="$TMP/$name"
  mkdir -p "$dir"
  (cd "$dir" && "$PY" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall()' "$fmu")
  guid="$("$PY" -c 'import sys; from fmpy import read_model_description as r; print(r(sys.argv[1]).guid)' "$fmu")"
  so="$dir/binaries/linux64/$name.so"
  if [ "$name" = PhantomContact ]; then
    motion_vr="$("$PY" -c 'import sys; from fmpy import read_model_description as r; print(next(v.valueReference for v in r(sys.argv[1]).modelVariables if v.name == "motion_file"))' "$fmu")"
    run "$name" "$so" "$guid" cycles "S:0=$TMP/flat.hf" "S:$motion_vr=$TMP/motion.csv"
    run "$name (bad surface file)" "$so" "$guid" failinit "S:0=$TMP/flat.hf.truncated"
    run "$name (motion time going back)" "$so" "$guid" failinit "S:0=$TMP/flat.hf" "S:$motion_vr=$TMP/motion.csv.backwards"
  elif [ "$name" = MotionGenerator ]; then
    run "$name" "$so" "$guid" cycles "S:0=$TMP/path.csv"
    run "$name (malformed path row)" "$so" "$guid" failinit "S:0=$TMP/path.csv.malformed"
  else
    run "$name" "$so" "$guid" cycles
  fi
done
exit $status
