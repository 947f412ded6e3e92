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
# The Cornell box's materials (cornell_box.mtl: white, red Kd 1 0 0 on the wall at x ≈ 550,
# green Kd 0 1 0 at x = 0) baked with --albedo mesh and 2 bounces: the white blocks' faces
# that look at the red wall (normal x > 0.9) must come out redder than green, those that
# look at the green wall greener than red (colour bleeding, from the file's own materials).
box="${1:-../shared/data}/meshes/tinyobjloader/cornell_box.obj"
if [ -f "$box" ]; then
    "$ylm" prt "$box" --mode interreflected --bounces 2 --rays 256 --l-max 2 --albedo mesh --no-progress -o "$out/box.npz" > /dev/null
    python3 - "$out/box.npz" <<'PY'
import ast, struct, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
def load(name):
    b = z.read(name + ".npy")
    hl = struct.unpack("<H", b[8:10])[0]
    shape = ast.literal_eval(b[10:10 + hl].decode("latin1"))["shape"]
    n = 1
    for s in shape:
        n *= s
    return shape, struct.unpack(f"<{n}d", b[10 + hl:10 + hl + 8 * n])
(nv, _), albedo = load("albedo")
(_, n, _), t = load("transfer")
_, normals = load("normals")
white = [v for v in range(nv) if albedo[3 * v:3 * v + 3] == (1.0, 1.0, 1.0)]
dc = lambda v, c: t[v * n * 3 + c]
to_red = [v for v in white if normals[3 * v] > 0.9]
to_green = [v for v in white if normals[3 * v] < -0.9]
bad = [v for v in to_red if not dc(v, 0) > dc(v, 1)] + [v for v in to_green if not dc(v, 1) > dc(v, 0)]
print(f"cornell box --albedo mesh: {len(to_red)} white vertices facing the red wall are red-tinted, {len(to_green)} facing the green wall green-tinted")
if len(to_red) < 2 or len(to_green) < 2 or bad:
    sys.exit(f"cornell box: no colour bleeding as expected (vertices {bad}; {len(to_red)}, {len(to_green)} facing the walls)")
PY
fi
# The Stanford bunny's glossy transfer matrices (shadowed, l_max 2): each is symmetric, and
# M_00 = (4π/N)·(visible rays)·y_00² is the fraction of the rays that see the sky: about
# 1/2 on open convex parts, far less in the crevices (under the ears, between the legs).
bunny="${1:-../shared/data}/meshes/common-3d-test-models/stanford-bunny.obj"
if [ -f "$bunny" ]; then
    "$ylm" prt "$bunny" --mode shadowed --glossy --rays 256 --l-max 2 --no-progress -o "$out/bunny_glossy.npz" > /dev/null
    python3 - "$out/bunny_glossy.npz" <<'PY'
import ast, struct, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
b = z.read("glossy.npy")
hl = struct.unpack("<H", b[8:10])[0]
nv, n, _ = ast.literal_eval(b[10:10 + hl].decode("latin1"))["shape"]
m = struct.unpack(f"<{nv * n * n}d", b[10 + hl:10 + hl + 8 * nv * n * n])
asym = max(abs(m[v * n * n + i * n + j] - m[v * n * n + j * n + i]) for v in range(0, nv, 97) for i in range(n) for j in range(n))
m00 = [m[v * n * n] for v in range(nv)]
print(f"bunny glossy: {nv} matrices ({n}x{n}), M_00 from {min(m00):.3f} to {max(m00):.3f}, asymmetry {asym:.1e}")
if asym != 0.0 or not (0.45 < max(m00) < 0.56) or not (min(m00) < 0.25):
    sys.exit("bunny glossy transfer: expected symmetric matrices and M_00 from < 0.25 (crevices) to about 1/2")
PY
fi
# Keenan Crane's Spot (a cow with a real UV atlas, 3225 vt): per-texel shadowed transfer on a
# 256² atlas. Inside texels lie between the darkest and brightest vertex rows (T_00 is an
# average over the same kind of surface points; a little margin for texels between vertices
# whose visibility differs), the charts cover a good part of the atlas, and the empty texels
# are zero.
spot="${1:-../shared/data}/meshes/common-3d-test-models/spot.obj"
if [ -f "$spot" ]; then
    "$ylm" prt "$spot" --mode shadowed --rays 256 --l-max 2 --texels 256 --no-progress -o "$out/spot_texels.npz" > /dev/null
    python3 - "$out/spot_texels.npz" <<'PY'
import ast, struct, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
def arr(name, code, size):
    b = z.read(name + ".npy")
    hl = struct.unpack("<H", b[8:10])[0]
    shape = ast.literal_eval(b[10:10 + hl].decode("latin1"))["shape"]
    count = 1
    for s in shape:
        count *= s
    return shape, struct.unpack(f"<{count}{code}", b[10 + hl:10 + hl + size * count])
(h, w, n), t = arr("texel_transfer", "f", 4)
_, cov = arr("texel_coverage", "q", 8)
(nv, _), vt = arr("transfer", "d", 8)
inside = [t[k * n] for k in range(h * w) if cov[k] == 2]
empty = [t[k * n] for k in range(h * w) if cov[k] == 0]
v00 = [vt[v * n] for v in range(nv)]
frac = len(inside) / (h * w)
print(f"spot texels: {len(inside)} inside ({frac:.0%}), T_00 from {min(inside):.3f} to {max(inside):.3f}; vertices {min(v00):.3f} to {max(v00):.3f}")
if not (0.3 < frac < 0.9) or any(e != 0.0 for e in empty) or min(inside) < min(v00) - 0.03 or max(inside) > max(v00) + 0.01:
    sys.exit("spot texel transfer: expected 30-90 % of the atlas inside, zeros outside, and texels within the vertices' range")
PY
fi
echo "shared-data checks passed"
