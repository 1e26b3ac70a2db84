#!/usr/bin/env bash
# The demo behind `make demo`: grows with the pipeline (see README).
set -euo pipefail
sedift-data --help
