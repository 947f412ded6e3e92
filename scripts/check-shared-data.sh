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
# The Cornell box's materials (cornell_box.mtl: white, red Kd 1 0 0, green Kd 0 1 0) baked
# with --albedo mesh: a vertex only the red wall uses has zero green and blue transfer
# (ρ_g = ρ_b = 0 there, directly and after a bounce), and the white surfaces get colour.
box="${1:-../shared/data}/meshes/tinyobjloader/cornell_box.obj"
if [ -f "$box" ]; then
    "$ylm" prt "$box" --mode interreflected --bounces 2 --rays 256 --l-max 2 --albedo mesh --no-progress -o "$out/box.npz" > /dev/null
    python3 - "$out/box.npz" <<'PY'
import struct, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
def load(name):
    b = z.read(name + ".npy")
    hl = struct.unpack("<H", b[8:10])[0]
    header = eval(b[10:10 + hl].decode("latin1"))
    n = 1
    for s in header["shape"]:
        n *= s
    return header["shape"], struct.unpack(f"<{n}d", b[10 + hl:10 + hl + 8 * n])
(nv, ch), albedo = load("albedo")
(_, n, _), t = load("transfer")
red = [v for v in range(nv) if albedo[3 * v:3 * v + 3] == (1.0, 0.0, 0.0)]
white = [v for v in range(nv) if albedo[3 * v:3 * v + 3] == (1.0, 1.0, 1.0)]
if not red or not white:
    sys.exit(f"cornell box: expected pure red and white vertices, got albedo {albedo[:12]}...")
for v in red:
    gb = [t[(v * n + i) * 3 + c] for i in range(n) for c in (1, 2)]
    if any(x != 0.0 for x in gb):
        sys.exit(f"cornell box: red-wall vertex {v} has green/blue transfer")
tinted = sum(1 for v in white if abs(t[v * n * 3] - t[v * n * 3 + 1]) > 1e-3 * abs(t[v * n * 3]))
print(f"cornell box --albedo mesh: {len(red)} red-wall vertices with zero green/blue transfer, {tinted} of {len(white)} white vertices tinted by the walls")
if tinted == 0:
    sys.exit("cornell box: no colour bleeding onto the white surfaces")
PY
fi
echo "shared-data checks passed"
