# Sourced by scripts/demo, scripts/test, scripts/check: make .venv and install the project into it.
# Usage: . scripts/_venv.sh [EXTRAS]   (EXTRAS e.g. "dev")
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$repo"
py=${PYTHON:-python3}
if ! "$py" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
  echo "error: Python >= 3.11 is needed ($py is $("$py" --version 2>&1 || echo missing))" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  echo "setting up .venv with $("$py" --version)..." >&2
  if ! "$py" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    echo "error: '$py -m venv' failed; on Debian/Ubuntu install it first: sudo apt-get install python3-venv" >&2
    exit 1
  fi
  .venv/bin/python -m pip install --quiet --upgrade pip >&2
fi
extras=${1:-}
spec="."
[ -n "$extras" ] && spec=".[$extras]"
stamp=".venv/.installed-$extras-$(cat pyproject.toml | cksum | cut -d' ' -f1)"
if [ ! -f "$stamp" ]; then
  echo "installing companion-nav${extras:+ with [$extras]} into .venv..." >&2
  .venv/bin/python -m pip install --quiet -e "$spec" >&2
  rm -f .venv/.installed-"$extras"-*
  touch "$stamp"
fi
