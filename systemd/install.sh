#!/usr/bin/env bash
# Install the companion daemon as a systemd service: /opt/companion (code + venv), /etc/companion (config),
# /var/lib/companion (state: the signing key), /var/log/companion (run summaries). docs/operations.md says more.
# Run as root from a checkout: sudo systemd/install.sh
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
[ "$(id -u)" = 0 ] || { echo "install.sh: run as root (sudo)" >&2; exit 1; }
# a dedicated system user, no login, no home; in dialout for the flight controller's serial port
getent group dialout >/dev/null || groupadd --system dialout
id companion >/dev/null 2>&1 || useradd --system --no-create-home --home-dir /var/lib/companion \
  --shell /usr/sbin/nologin --user-group companion
usermod -a -G dialout companion
mkdir -p /opt/companion /etc/companion
# systemd would create these at the first start (StateDirectory=, LogsDirectory=); made now so that the key can go in
install -d -o companion -g companion -m 0700 /var/lib/companion
install -d -o companion -g companion -m 0750 /var/log/companion
rm -rf /opt/companion/docs && cp -r "$src/docs" /opt/companion/docs
[ -x /opt/companion/.venv/bin/python ] || python3 -m venv /opt/companion/.venv
/opt/companion/.venv/bin/pip install --quiet --upgrade "$src"  # a copy, not an editable link to the checkout
# the example configuration: a serial device or loopback only; an existing one is kept
[ -f /etc/companion/companion.toml ] || install -m 0644 "$src/systemd/companion.toml" /etc/companion/companion.toml
/opt/companion/.venv/bin/python -c "from companion.config_file import load_config; load_config('/etc/companion/companion.toml')"
install -m 0644 "$src/systemd/companion.service" /etc/systemd/system/companion.service
systemctl daemon-reload
cat <<'TXT'
installed companion.service (user companion, in dialout).
  configuration: /etc/companion/companion.toml (then: systemctl reload companion, or restart for link keys)
  state:         /var/lib/companion (StateDirectory=companion, mode 0700, the daemon's $STATE_DIRECTORY)
  logs:          journalctl -u companion; run summaries in /var/log/companion ($LOGS_DIRECTORY)
MAVLink signing (docs/signing.md): the key lives in the state directory, readable by the daemon only:
  sudo -u companion /opt/companion/.venv/bin/companion keygen --out /var/lib/companion/signing.key
and load the passphrase it prints into the flight controller. Then: systemctl enable --now companion
TXT
