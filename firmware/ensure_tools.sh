#!/bin/sh
# Usage: firmware/ensure_tools.sh CHECK=PACKAGE ...
# CHECK is a command name, or a path test "file:PATH". Missing tools are installed with apt-get
# when running as root (CI, containers); otherwise the script names the packages and fails.
set -eu
missing=""
for spec in "$@"; do
    check=${spec%%=*}
    pkg=${spec#*=}
    case $check in
        file:*) [ -e "${check#file:}" ] || missing="$missing $pkg" ;;
        *) command -v "$check" >/dev/null 2>&1 || missing="$missing $pkg" ;;
    esac
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing:$missing"
    apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
else
    echo "missing packages:$missing (install them, e.g. sudo apt-get install$missing)" >&2
    exit 1
fi
