#!/usr/bin/env bash
# The main job: the paper's 50-ball case through every code, plus its exact equilibrium.
# Results go to runs/paper_50_balls/<code>/ (positions.csv, contacts.csv, energy.csv,
# trace.csv, run.json, and the generated input and logs of the external codes).
set -euo pipefail
cd "$(dirname "$0")/.."
CASE=reference_cases/paper_50_balls.toml
OUT=runs/paper_50_balls
.venv/bin/scarab equilibrium "$CASE" --out "$OUT/equilibrium"
for code in scarab yade liggghts; do
  .venv/bin/scarab run "$CASE" --code "$code" --out "$OUT/$code"
done
echo "results: $OUT/{equilibrium,scarab,yade,liggghts}/"
