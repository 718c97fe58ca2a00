#!/usr/bin/env bash
# Set up a development environment from a clean clone: .venv, torch (CPU), the Vulkan
# CPU driver when no Vulkan device exists (needs root), the core and every built-in
# plugin in editable mode, and the dev tools. Safe to run again: it skips what is there.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PY=${PYTHON:-python3}

log() { printf '\033[1m[setup]\033[0m %s\n' "$*"; }

# 1. Vulkan CPU driver. SAPIEN's renderer needs VK_KHR_external_semaphore_fd, which Mesa's
#    lavapipe has from 24.3; Debian 12 ships 22.3, bookworm-backports has 25.x.
have_gpu_icd() { ls /usr/share/vulkan/icd.d/ /etc/vulkan/icd.d/ 2>/dev/null | grep -q nvidia; }
mesa_ok() {
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
  [ -n "$v" ] && dpkg --compare-versions "$v" ge 24.3
}
if command -v dpkg-query >/dev/null && ! have_gpu_icd && ! mesa_ok; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    src=/etc/apt/sources.list.d/debian.sources
    bp=/etc/apt/sources.list.d/anyuser-backports.sources
    if [ -f "$src" ] && [ ! -f "$bp" ] && grep -q bookworm "$src"; then
      uris=$(grep -m1 '^URIs:' "$src")
      signed=$(grep -m1 '^Signed-By:' "$src")
      printf 'Types: deb\n%s\nSuites: bookworm-backports\nComponents: main\n%s\n' \
        "$uris" "$signed" > "$bp"
    fi
    log "installing the Vulkan CPU driver (mesa-vulkan-drivers from bookworm-backports)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -t bookworm-backports \
      mesa-vulkan-drivers libvulkan1 >/dev/null || log "WARNING: Vulkan driver install failed; rendering will be unavailable"
  else
    log "WARNING: no Vulkan device and not root: install mesa-vulkan-drivers >= 24.3 for SAPIEN rendering"
  fi
fi

# 1b. Chromium for the tablet page's end-to-end test (playwright drives Debian's browser;
#     playwright's own browser download is not used).
if ! command -v chromium >/dev/null && command -v apt-get >/dev/null; then
  if [ "$(id -u)" = 0 ]; then
    log "installing chromium (tablet end-to-end test)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
      || log "WARNING: chromium install failed; the tablet browser test will be skipped"
  else
    log "WARNING: chromium missing and not root: the tablet browser test will be skipped"
  fi
fi

# 2. The virtual environment.
if [ ! -x "$VENV/bin/python" ]; then
  log "creating $VENV"
  "$PY" -m venv "$VENV"
fi
PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip setuptools wheel

# 3. torch first, CPU build: a bare "torch" would pull a multi-GB CUDA build.
if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
  log "installing torch 2.13.0 (CPU)"
  $PIP install -q "torch==2.13.0"
fi

# 4. The core and every built-in plugin, editable, exactly as a third party installs plugins.
log "installing anyuser and the built-in plugins (editable)"
plugins=$(find plugins -mindepth 3 -maxdepth 3 -name pyproject.toml -printf '%h\n' | sort)
args=(-e ".[dev]")
for p in $plugins; do args+=(-e "$p"); done
$PIP install -q --no-build-isolation "${args[@]}"
# an independent rmw_zenoh implementation the ROS 2 plugin's wire tests compare against; only its
# pure-Python modules are read (its own dependencies are a git client and progress bars)
$PIP install -q --no-deps "zenoh-ros2-sdk==0.1.8"
log "done: $("$VENV/bin/anyuser" version)"
