#!/bin/sh
# Usage: firmware/ensure_tools.sh check|install CHECK=PACKAGE ...
# CHECK is a command name, or a path test "file:PATH".
#   check    name the packages of the missing tools and fail; never installs (what build rules use)
#   install  install the missing ones with apt-get (as root; the explicit `make *-tools` targets)
set -eu
mode=${1:-}
case $mode in check|install) shift ;; *) echo "usage: $0 check|install CHECK=PACKAGE ..." >&2; exit 2 ;; esac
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
if [ "$mode" = install ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing:$missing"
    apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
elif [ "$mode" = install ]; then
    echo "missing packages:$missing (install them as root: apt-get install$missing)" >&2
    exit 1
else
    echo "missing packages:$missing (install them as root: apt-get install$missing, or make firmware-tools, check-c-tools, fuzz-tools)" >&2
    exit 1
fi
