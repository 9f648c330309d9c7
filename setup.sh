#!/usr/bin/env bash
# Install everything dem-cal needs on Debian 12 and run one thing:
#   bash setup.sh demo     install, then run the example study end to end
#   bash setup.sh test     install, then run the test suite (extra arguments go to pytest)
#   bash setup.sh          install only
# Installs Debian's yade (2023.02a) and a virtual environment .venv with the pip dependencies.
set -euo pipefail
cd "$(dirname "$0")"
mode="${1:-install}"
[ $# -gt 0 ] && shift

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

need_apt=()
[ -x /usr/bin/yade ] && ls /usr/lib/*/yade*/py/yade/__init__.py >/dev/null 2>&1 || need_apt+=(yade)
/usr/bin/python3 -c 'import ensurepip, venv' 2>/dev/null || need_apt+=(python3-venv)
/usr/bin/python3 -c 'import scipy' 2>/dev/null || need_apt+=(python3-scipy)  # the meta-particle helpers (graphs, k-d trees)
/usr/bin/python3 -c 'import yaml' 2>/dev/null || need_apt+=(python3-yaml)  # material cards in a YADE script (yade_scenes/card_rock.py)
command -v ss >/dev/null || need_apt+=(iproute2)
command -v pgrep >/dev/null || need_apt+=(procps)
if [ "$mode" = test ]; then  # the report's browser test: Debian's headless Chromium and its driver
  command -v chromium >/dev/null || need_apt+=(chromium)
  command -v chromedriver >/dev/null || need_apt+=(chromium-driver)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: apt-get install ${need_apt[*]}"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[test]'

case "$mode" in
  demo) exec .venv/bin/dem-cal all examples/brazilian_granite.yaml ;;
  test) exec .venv/bin/python -m pytest "$@" ;;
  install) echo "setup: done; the command is .venv/bin/dem-cal" ;;
  *) echo "usage: bash setup.sh [demo|test|install]" >&2; exit 2 ;;
esac
