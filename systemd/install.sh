#!/usr/bin/env bash
# Install the companion daemon as a systemd service: /opt/companion (code + venv), /etc/companion (config).
# Run as root from a checkout: sudo systemd/install.sh
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
[ "$(id -u)" = 0 ] || { echo "install.sh: run as root (sudo)" >&2; exit 1; }
id companion >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin companion
mkdir -p /opt/companion /etc/companion
rm -rf /opt/companion/docs && cp -r "$src/docs" /opt/companion/docs
[ -x /opt/companion/.venv/bin/python ] || python3 -m venv /opt/companion/.venv
/opt/companion/.venv/bin/pip install --quiet --upgrade "$src"  # a copy, not an editable link to the checkout
[ -f /etc/companion/companion.toml ] || cp "$src/systemd/companion.toml" /etc/companion/companion.toml
/opt/companion/.venv/bin/python -c "from companion.config import load_config; load_config('/etc/companion/companion.toml')"
install -m 0644 "$src/systemd/companion.service" /etc/systemd/system/companion.service
systemctl daemon-reload
echo "installed; edit /etc/companion/companion.toml, then: systemctl enable --now companion"
