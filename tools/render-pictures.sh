#!/usr/bin/env bash
# Regenerates docs/pictures/ from scratch: runs each pictured scene with the
# release binary into a scratch folder, up to the frame shown, and renders
# that frame with tools/render.py. Runs are deterministic, so the pictures
# come out the same on any machine and thread count (up to ParaView's
# rasterisation).
#
# Needs a Rust toolchain, ParaView's pvpython (Debian 12: `apt-get install
# paraview`, 5.11) and, without a display, xvfb-run (`apt-get install xvfb
# xauth`). Takes about 6 minutes on 2 cores, most of it SPHERIC Test 2, and
# the raindrop's crown about 7 more (13 CPU-minutes).
#
# Usage: tools/render-pictures.sh [SCRATCH]
#   SCRATCH  folder for the runs, kept afterwards (default: a temporary
#            folder, removed at the end)
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${DISPLAY:-}" ]; then
    exec xvfb-run -a -s "-screen 0 1280x1024x24" "$0" "$@"
fi

cargo build --release --quiet
target=${CARGO_TARGET_DIR:-target}
sparsph=$(cd "$target/release" && pwd)/sparsph

if [ $# -ge 1 ]; then
    work=$1
    mkdir -p "$work"
else
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
fi
pictures=docs/pictures
mkdir -p "$pictures"

# simulate NAME SCENE [sparsph run options]: a fresh run into $work/NAME.
simulate() {
    local name=$1 scene=$2
    shift 2
    rm -rf "${work:?}/$name"
    echo "== sparsph run $scene $*" >&2
    "$sparsph" run "$scene" --out "$work/$name" "$@"
}

# picture PNG NAME [render.py options]: renders a frame of $work/NAME into
# docs/pictures/PNG. Where the X server drops a new connection now and then,
# pvpython aborts with "bad X server connection" before it draws anything;
# such an attempt is repeated, up to 5 times.
picture() {
    local png=$1 name=$2 attempt status
    shift 2
    for attempt in 1 2 3 4 5; do
        status=0
        pvpython tools/render.py "$work/$name" --out "$pictures/$png" --colours 256 "$@" \
            2>"$work/render.err" || status=$?
        if [ "$status" = 0 ]; then
            return 0
        fi
        if ! grep -q "bad X server connection" "$work/render.err"; then
            cat "$work/render.err" >&2
            return "$status"
        fi
        echo "render.py: the X server dropped the connection (attempt $attempt), again" >&2
    done
    cat "$work/render.err" >&2
    return 1
}

# The course dam break mid-flow: 0.3 s, the front past the middle of the box.
simulate dam_break dam_break --frames 31
picture dam_break.png dam_break --frame 30 --azimuth=-45 --elevation 30 --range 0 4

# The course drop landing, 0.3 s: the course model's start (over-dense by
# its mass normalisation) has spread the sphere into a loose cloud.
simulate drop drop --frames 31
picture drop.png drop --frame 30 --azimuth=-45 --elevation 20 --range 0 6

# The splash: the drop entering the pool, 0.07 s; the camera fits the water.
simulate splash scenes/splash.toml --frames 8
picture splash.png splash --frame 7 --fit data --no-outline --elevation 20 --range 0 3

# The funnel (an STL mesh): the ball meets the funnel and drains, 0.16 s.
# Speeds above 3 m/s saturate: a few particles reach 15 m/s in this frame,
# the pressure spike of the impact.
simulate funnel scenes/funnel.toml --frames 9
picture funnel.png funnel --frame 8 --elevation 20 --zoom 1.7 --range 0 3

# SPHERIC Test 2: the wave has hit the box and runs up its face, 0.55 s.
simulate spheric_test2 scenes/spheric_test2.toml --frames 12
picture spheric_test2.png spheric_test2 --frame 11 --elevation 30 --range 0 6

# The same frame as a free surface, where this sparsph has `sparsph surface`.
if "$sparsph" surface --help > /dev/null 2>&1; then
    "$sparsph" surface "$work/spheric_test2" --frames 11
    picture spheric_test2_surface.png spheric_test2 --frame 11 --surface --elevation 30 \
        --range 0 6
else
    echo "render-pictures.sh: no \`sparsph surface\`: spheric_test2_surface.png not made" >&2
fi

# The raindrop (wcsph, surface tension): the crown 1.5 ms after the start,
# 1.45 ms after the drop met the film, jets and droplets leaving its rim.
# The longest run here: 1.5 ms of 82 624 particles, about 5 300 steps.
simulate raindrop scenes/raindrop.toml --frames 16
picture raindrop_crown.png raindrop --frame 15 --no-outline --elevation 25 --zoom 1.4 \
    --range 0 4

ls -l "$pictures"
