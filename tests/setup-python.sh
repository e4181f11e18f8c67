#!/usr/bin/env bash
# Creates the project's Python environment (.venv at the repository root) with the pinned
# packages of tests/requirements.txt. Idempotent: reinstalls only when the requirements change.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="$root/.venv"
req="$root/tests/requirements.txt"
stamp="$venv/.requirements.sha256"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
    echo "$want" > "$stamp"
fi
# The rerun CLI sends no usage data from this project's environment.
"$venv/bin/rerun" analytics disable >/dev/null 2>&1 || true
