#!/usr/bin/env bash
# Extra checks on the real data in ../shared/data (run by .ci/run when it exists; the test
# suite itself never needs it). Debevec's Eucalyptus Grove and St. Peter's probes as angular
# map and as vertical cross must give the same l ≤ 2 coefficients: the two layouts share no
# code but the SH evaluation, so agreement pins their orientation on real files.
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-../shared/data}/envmaps/debevec-glslviewer"
if [ ! -d "$data" ]; then
    echo "no shared data at $data: skipped"
    exit 0
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
ylm="${YLM:-target/release/ylm}"
[ -x "$ylm" ] || cargo build --release -q -p ylm-cli
for f in rnl_probe rnl_cross; do
    "$ylm" light "$data/$f.hdr" --l-max 2 --no-cs-phase -o "$out/$f" > /dev/null
done
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
a = json.load(open(f"{out}/rnl_probe/coefficients.json"))["coefficients"]
b = json.load(open(f"{out}/rnl_cross/coefficients.json"))["coefficients"]
scale = max(abs(v) for v in a[0])
worst = max(abs(x - y) for ra, rb in zip(a, b) for x, y in zip(ra, rb)) / scale
print(f"rnl probe vs cross, l <= 2: max |difference| / |c00| = {worst:.2e}")
if worst > 1e-3:
    sys.exit("angular map and vertical cross disagree: a layout is mis-oriented")
PY
YLM="$ylm" ./scripts/reproduce-rh-table.sh "${1:-../shared/data}"
echo "shared-data checks passed"
