#!/bin/bash
# after both crowd runs: select each on its validation set, ship both, evaluate on every suite
set -euo pipefail
cd /work/main && . .venv/bin/activate
r0=$(ls -d runs/mix__crowd__0__*); r1=$(ls -d runs/mix__crowd__1__*)
risknav select $r0 --min-steps 210000 --episodes 20 --room-episodes 3 --workers 2 --ship crowd-s0 2>&1 | tail -8
risknav select $r1 --min-steps 210000 --episodes 20 --room-episodes 3 --workers 2 --ship crowd-s1 2>&1 | tail -8
