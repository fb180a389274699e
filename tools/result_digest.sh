#!/usr/bin/env bash
# usage: tools/result_digest.sh SRC_DIR OUT_DIR -- the no-result-change check of a refactor:
# runs table1 (20 runs, seed 3), fig11 (10), faults (5), corridor_wall seed 2 and fig11 on IR-SIM
# on fresh stores with the code of SRC_DIR/src, and writes OUT_DIR/digest.txt (every per-trial
# row and result.json, timing and version keys dropped). Two checkouts give the same digest
# when the change moved no result: diff A/digest.txt B/digest.txt (only the stores' code
# version lines may differ). PYTHON names the interpreter (default: python).
set -eu
[ $# -eq 2 ] || { echo "usage: $0 SRC_DIR OUT_DIR" >&2; exit 2; }
src=$(cd "$1" && pwd); out=$2
if [ -e "$out" ] && [ -n "$(ls -A "$out" 2>/dev/null)" ]; then
  echo "error: OUT_DIR $out exists and is not empty (the digest needs fresh stores)" >&2; exit 2
fi
mkdir -p "$out"
export PYTHONPATH=$src/src
py=${PYTHON:-python}
cd "$out"
$py -m tetherswarm experiment table1 --runs 20 --seed 3 --jobs 1 --out t1 --no-progress >t1.log 2>&1 || echo "table1 rc $?"
$py -m tetherswarm experiment fig11 --runs 10 --jobs 1 --out f11 --no-progress >f11.log 2>&1 || echo "fig11 rc $?"
$py -m tetherswarm experiment faults --runs 5 --jobs 1 --out flt --no-progress >flt.log 2>&1 || echo "faults rc $?"
$py -m tetherswarm run corridor_wall --seed 2 --out cw --quiet >cw.log 2>&1 || echo "corridor rc $?"
$py -m tetherswarm run fig11 --backend irsim --out ir --quiet >ir.log 2>&1 || echo "irsim rc $?"
$py - <<'PY' > digest.txt
import json, sqlite3, glob, os
DROP = ("time", "timing", "elapsed", "seconds", "version", "duration", "created")
def clean(o):
    if isinstance(o, dict):
        return {k: clean(v) for k, v in sorted(o.items()) if not any(d in k.lower() for d in DROP)}
    if isinstance(o, list):
        return [clean(v) for v in o]
    return o
for db in sorted(glob.glob("*/*.sqlite")):
    con = sqlite3.connect(db)
    for (t,) in con.execute("select name from sqlite_master where type='table'"):
        cols = [c[1] for c in con.execute(f"pragma table_info({t})")]
        keep = [c for c in cols if not any(d in c.lower() for d in DROP)]
        for row in con.execute(f"select {','.join(keep)} from {t} order by 1,2"):
            r = []
            for v in row:
                if isinstance(v, (bytes,)):
                    v = v.hex()
                elif isinstance(v, str) and v[:1] in "{[":
                    try: v = json.dumps(clean(json.loads(v)), sort_keys=True)
                    except Exception: pass
                r.append(v)
            print(db, t, r)
for rj in sorted(glob.glob("*/result.json")):
    print(rj, json.dumps(clean(json.load(open(rj))), sort_keys=True))
PY
wc -l digest.txt
