#!/usr/bin/env bash
# The demo behind `make demo`: the whole pipeline on a synthetic FLIR One Pro session.
#   synth -> inspect -> calibrate -> build-dataset -> inspect/verify
#   -> train regular + augmented -> evaluate both -> compare
# Everything lands in $DEMO_OUT (default demo-out/); a rerun starts afresh.
# Sizes are chosen for a few minutes on 2 CPU cores; raise CAPTURES/EPOCHS for a better model.
set -euo pipefail

OUT=${DEMO_OUT:-demo-out}
CAPTURES=${DEMO_CAPTURES:-60}
EPOCHS=${DEMO_EPOCHS:-30}
SIZE=${DEMO_SIZE:-96x128}
WIDTH=${DEMO_WIDTH:-0.125}
SHARED=${SEDIFT_SHARED:-../shared}

step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

rm -rf "$OUT"
mkdir -p "$OUT"

if [ -f "$SHARED/samples/flir/flir_one_example.jpg" ]; then
  step "A real FLIR radiometric JPEG (from $SHARED/samples/flir)"
  sedift-data inspect "$SHARED/samples/flir/flir_one_example.jpg"
fi

step "1. Synthetic FLIR One Pro session: $CAPTURES scene captures + 15 heated-board views"
sedift-data synth "$OUT/session" --captures "$CAPTURES" --boards 15 --seed 0
first=$(find "$OUT/session/captures/urban" -name '*.jpg' | sort | head -n 1)
sedift-data inspect "$first"

step "2. Calibrate the rig from the board views"
board=$(python -c "import json,sys; b=json.load(open(sys.argv[1]))['board']; print('%dx%d %g' % (b['inner_corners'][0], b['inner_corners'][1], b['square_m']*1000))" "$OUT/session/truth.json")
read -r corners square_mm <<<"$board"
sedift-data calibrate "$OUT/session/boards" --board chessboard --corners "$corners" \
  --square-mm "$square_mm" --out "$OUT/rig.json" --report "$OUT/calib-report"

step "3. Build the dataset (registration to 480x640, 72 h weather from the session's CSV, HDF5 shards)"
sedift-data build-dataset "$OUT/session/captures" --rig "$OUT/rig.json" \
  --weather "csv:$OUT/session/weather.csv" --store "$OUT/weather.sqlite" \
  --out "$OUT/data" --split 0.6,0.2,0.2 --shard-size 16
sedift-data inspect "$OUT/data" --preview "$OUT/data-preview.png"
sedift-data verify "$OUT/data"

for arch in regular augmented; do
  step "4. Train the $arch network ($SIZE, width $WIDTH, up to $EPOCHS epochs)"
  sedift train "$OUT/data" --arch "$arch" --size "$SIZE" --width "$WIDTH" \
    --epochs "$EPOCHS" --seed 0 --out "$OUT/runs/$arch"
done

for arch in regular augmented; do
  step "5. Evaluate the $arch network on the test split"
  sedift evaluate "$OUT/runs/$arch/best.pt" "$OUT/data" --split test --out "$OUT/eval/$arch"
done

step "6. Compare"
sedift compare "$OUT/eval/regular" "$OUT/eval/augmented" --out "$OUT/compare"

step "Where to look"
cat <<EOT
  calibration report  $OUT/calib-report/   (per-view errors, coverage, residuals, verdict)
  dataset             $OUT/data/           (shards, manifest.json, rejects.csv); preview $OUT/data-preview.png
  training runs       $OUT/runs/{regular,augmented}/  (metrics.csv, loss_curve.png, best.pt)
  evaluations         $OUT/eval/{regular,augmented}/  (report.json, tables.md, roc_*.png, examples.png)
  comparison          $OUT/compare/
EOT
