#!/usr/bin/env bash
# Reproduce Ramamoorthi & Hanrahan 2001's table of l <= 2 radiance coefficients (Eucalyptus
# Grove, St. Peter's Basilica) from Debevec's probes: the angular map and the vertical cross
# of the Grove, the vertical cross of St. Peter's.
#
#   ./scripts/reproduce-rh-table.sh [../shared/data]
#
# What the paper used, found by this script (docs/CONVENTIONS.md, "Reference: R&H 2001"):
# - basis: real SH without the Condon–Shortley phase (`--no-cs-phase`);
# - frame: x_RH = x, y_RH = z, z_RH = y in ylm's frame (+y up, the y and z axes swapped):
#   `ylm light --up y` gives the engine frame (x, y, z)_e = (x, z, -y)_ylm, and mirroring
#   z_e multiplies each coefficient by (-1)^(l+m);
# - scale: the paper's numbers are 1/10 of the raw integrals ∫ L y_lm dω of these files.
# Every entry must match to its printed precision: |0.1 c - table| <= 0.005, plus 0.001 for
# the files' resampling (these are not the exact images of 2001).
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-../shared/data}/envmaps/debevec-glslviewer"
if [ ! -d "$data" ]; then
    echo "no probes at $data: skipped"
    exit 0
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
ylm="${YLM:-target/release/ylm}"
[ -x "$ylm" ] || cargo build --release -q -p ylm-cli
for f in rnl_probe rnl_cross stpeters_cross; do
    "$ylm" light "$data/$f.hdr" --l-max 2 --no-cs-phase --up y --no-preview -o "$out/$f" > /dev/null 2>&1
done
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
# Ramamoorthi & Hanrahan, "An efficient representation for irradiance environment maps",
# SIGGRAPH 2001, Figure 2 (L00, L1-1, L10, L11, L2-2, L2-1, L20, L21, L22; RGB).
grove = [[.38, .43, .45], [.29, .36, .41], [.04, .03, .01], [-.10, -.10, -.09], [-.06, -.06, -.04],
         [.01, -.01, -.05], [-.09, -.13, -.15], [-.06, -.05, -.04], [.02, -.00, -.05]]
peter = [[.36, .26, .23], [.18, .14, .13], [-.02, -.01, -.00], [.03, .02, .01], [.02, .01, .00],
         [-.05, -.03, -.01], [-.09, -.08, -.07], [.01, .00, .00], [-.08, -.03, .00]]
lm = [(0, 0), (1, -1), (1, 0), (1, 1), (2, -2), (2, -1), (2, 0), (2, 1), (2, 2)]
bad = 0
for name, table in [("rnl_probe", grove), ("rnl_cross", grove), ("stpeters_cross", peter)]:
    c = json.load(open(f"{out}/{name}/coefficients.json"))
    assert c["conventions"]["cs_phase"] is False and c["conventions"]["up"] == "+Y"
    print(f"{name}:  ylm (x 1/10, R&H frame)          R&H 2001")
    worst = 0.0
    for (l, m), row, want in zip(lm, c["coefficients"], table):
        got = [0.1 * (-1) ** ((l + m) % 2) * v for v in row]
        d = max(abs(g - w) for g, w in zip(got, want))
        worst = max(worst, d)
        flag = "" if d <= 0.005 else ("  (within resampling)" if d <= 0.006 else "  MISMATCH")
        bad += d > 0.006
        print(f"  L{l}{m:+d}  " + " ".join(f"{g:+.3f}" for g in got) + "    " + " ".join(f"{w:+.2f}" for w in want) + flag)
    print(f"  worst |difference| = {worst:.4f}")
if bad:
    sys.exit(f"{bad} entries differ from the published table by more than 0.006")
print("R&H 2001 table reproduced")
PY
