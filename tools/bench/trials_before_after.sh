#!/usr/bin/env bash
# Two teleop-lab binaries, interleaved in one run: `teleop-lab run` of a 60-s trial (whole
# process) and the 144-trial sweep with --jobs 2 (6 modes x 8 delays x 3 seeds, the issue-13
# target), then the 54-trial sweep of issue 13 part 3 compared per cell (results.csv).
#
#   [SWEEP_ROUNDS=2] tools/bench/trials_before_after.sh BEFORE_BIN AFTER_BIN [OUT_DIR] [ROUNDS]
#
# Prints the load average before and after, every timing, and the per-cell comparison.
set -euo pipefail
before=$1
after=$2
out=${3:-/tmp/trials_before_after}
rounds=${4:-5}
mkdir -p "$out"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"

ms() { # wall ms of a command
  local t0 t1
  t0=$(date +%s%N)
  "$@" >/dev/null 2>&1
  t1=$(date +%s%N)
  echo $(((t1 - t0) / 1000000))
}

for r in $(seq 1 "$rounds"); do
  for which in before after; do
    bin=${!which}
    echo "run $which round $r: $(ms "$bin" run --mode hc --delay-ms 300 --seed 1 --out "$out/run-$which") ms"
  done
done
for r in $(seq 1 "${SWEEP_ROUNDS:-2}"); do
  for which in before after; do
    bin=${!which}
    rm -rf "$out/sweep144-$which"
    echo "sweep144 --jobs 2 $which round $r: $(ms "$bin" sweep --delays-ms 0,50,100,200,400,800,1200,2000 \
      --seeds 3 --jobs 2 --out "$out/sweep144-$which") ms"
  done
done
for which in before after; do
  bin=${!which}
  rm -rf "$out/sweep54-$which"
  echo "sweep54 --jobs 2 $which: $(ms "$bin" sweep --modes hc,kv,wave --env foam,tissue,foam-to-tissue \
    --delays-ms 0,300 --seeds 3 --jobs 2 --out "$out/sweep54-$which") ms"
done
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
cmp "$out/run-before/summary.json" "$out/run-after/summary.json" &&
  echo "teleop-lab run: summary.json identical"
python3 - "$out/sweep54-before/results.csv" "$out/sweep54-after/results.csv" <<'EOF'
import csv, sys
a = list(csv.DictReader(open(sys.argv[1])))
b = list(csv.DictReader(open(sys.argv[2])))
assert len(a) == len(b), (len(a), len(b))
key = ("mode", "delay_ms", "seed", "env")
skip = set(key) | {"wall_ms"}
cols = [c for c in a[0] if c not in skip]
same = 0
worst = {c: (0.0, None) for c in cols}
for ra, rb in zip(a, b):
    assert tuple(ra[k] for k in key) == tuple(rb[k] for k in key)
    if all(ra[c] == rb[c] for c in cols):
        same += 1
    for c in cols:
        x, y = float(ra[c]), float(rb[c])
        d = abs(x - y) / max(abs(x), 1e-12) if x == x and y == y else 0.0
        if d > worst[c][0]:
            worst[c] = (d, "/".join(ra[k] for k in key) + f" {x} -> {y}")
print(f"{same} of {len(a)} cells identical in every column but wall_ms")
for c in cols:
    print(f"  {c}: largest relative change {worst[c][0]:.3g} {worst[c][1] or ''}")
wa = sorted(float(r["wall_ms"]) for r in a)
wb = sorted(float(r["wall_ms"]) for r in b)
print(f"per-trial wall_ms median (2 jobs): before {wa[len(wa)//2]:.1f}, after {wb[len(wb)//2]:.1f}")
EOF
