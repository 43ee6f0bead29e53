#!/usr/bin/env bash
# Opens a page (a `sim-harness view` replay, say) in Firefox ESR on a virtual X display
# with Mesa's software OpenGL, waits, and saves a screenshot of the whole display.
# Headless Firefox (`--headless --screenshot`) gives no WebGL context on a machine without
# a GPU; a real window under Xvfb does. See docs/experiments.md (2026-12-18, viewer).
#
#   apt-get install firefox-esr xvfb xauth x11-apps imagemagick libgl1-mesa-dri
#   docs/scripts/firefox-xvfb-screenshot.sh 'file:///abs/path/walk.html#t=41.3' shot.png
set -euo pipefail
url="${1:?usage: firefox-xvfb-screenshot.sh URL OUT.png [SECONDS]}"
out="${2:?usage: firefox-xvfb-screenshot.sh URL OUT.png [SECONDS]}"
wait_s="${3:-25}"
work="$(mktemp -d)"
trap 'kill "${fpid:-}" "${xpid:-}" 2>/dev/null || true; rm -rf "$work"' EXIT
display=":77"
Xvfb "$display" -screen 0 1280x900x24 >"$work/xvfb.log" 2>&1 &
xpid=$!
sleep 2
mkdir -p "$work/profile"
HOME="$work" DISPLAY="$display" LIBGL_ALWAYS_SOFTWARE=1 \
    firefox-esr --no-remote --new-instance --profile "$work/profile" \
    --width 1280 --height 900 "$url" >"$work/firefox.log" 2>&1 &
fpid=$!
sleep "$wait_s"
xwd -root -silent -display "$display" >"$work/shot.xwd"
# Debian's ImageMagick; a `convert` earlier on the PATH may be something else.
/usr/bin/convert "$work/shot.xwd" "$out"
echo "wrote $out"
