#!/usr/bin/env bash
# Reruns the trade study with other VOR/DME figures and prints the `briefing` variant's VOR/DME
# row, its deviation from the briefing (26/36/54/88/93/106 m) and the largest retro+VOR/DME /
# retro ratio: the evidence table of docs/study.md ("The VOR/DME row").
# Usage: scripts/vordme-sweep.sh DME_SIGMA_NMI BEARING_SIGMA_DEG STATION_NORTH_KM STATION_EAST_KM [FROM_H TO_H]
# The binary is $DOVETAIL, else ${CARGO_TARGET_DIR:-target}/release/dovetail (build it first).
set -euo pipefail
[ $# -ge 4 ] || { sed -n 2,6p "$0"; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${DOVETAIL:-${CARGO_TARGET_DIR:-$root/target}/release/dovetail}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed -e "s/^dme_sigma_nmi = [0-9.e-]*/dme_sigma_nmi = $1/" \
    -e "s/^bearing_sigma_deg = [0-9.e-]*/bearing_sigma_deg = $2/" \
    -e "s/^station_north_km = [0-9.e-]*/station_north_km = $3/" \
    -e "s/^station_east_km = [0-9.e-]*/station_east_km = $4/" \
    -e "s/^steady_state_from_h = [0-9.]*/steady_state_from_h = ${5:-3.0}/" \
    -e "s/^steady_state_to_h = [0-9.]*/steady_state_to_h = ${6:-4.0}/" \
    "$root/pipelines/lasernav-study.toml" >"$tmp/study.toml"
"$bin" study "$tmp/study.toml" --json >"$tmp/study.json"
python3 - "$tmp/study.json" "$*" <<'PY'
import json, sys
cases = json.load(open(sys.argv[1]))["cases"]
def peak(navaid, t):
    return next(c["position_max_steady_m"] for c in cases
                if c["variant"] == "briefing" and c["navaid"] == navaid and c.get("interval_s") == t)
intervals, want = [14, 35, 180, 900, 1800, 2700], [26, 36, 54, 88, 93, 106]
row = [peak("vor-dme", t) for t in intervals]
dev = [r / w - 1 for r, w in zip(row, want)]
both = min(peak("vor-dme-and-retroreflector", t) / peak("retroreflector", t) for t in intervals)
print(f"{sys.argv[2]:<28}", " ".join(f"{r:6.1f}" for r in row), "| dev", " ".join(f"{d:+5.0%}" for d in dev),
      f"| worst {max(map(abs, dev)):.0%} | both/retro min {both:.3f}")
PY
