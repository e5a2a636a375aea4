#!/usr/bin/env bash
# The shading methods under real environment maps: each variant's error per sphere against the
# references (the fitted SG light and the true map).
#
# Usage: scripts/real-maps.sh [OUT_DIR] [MAP ...]      (from the repo root; default OUT_DIR
#        benches/results, default maps: the eight below). Writes OUT_DIR/real-maps.md; the renders
#        (EXR, PNG, error images, contact sheets, logs) and fetched maps go to WORK_DIR.
# Env:   ASG (default target/release/asg), SIZE (default 144x48), LOBES (default 24; a list such as
#        "8 24 64" sweeps the SG lobe count), RENDER_ARGS (extra `asg render` arguments, e.g. --no-gpu),
#        WORK_DIR (default target/real-maps), NAME (default real-maps: the results file's name),
#        REUSE=1 (keep the renders already in WORK_DIR and only rebuild the table),
#        FETCH_ONLY=1 (only fetch the maps, by default all 18 of the npm set, into WORK_DIR/maps:
#        what `asg bench --fits` reads there)
#
# Maps: the CC0 lat-long HDRIs of the npm package @pmndrs/assets (512 x 256). Three are vendored in
# tests/data/hdri (see its LICENSE.md); the others are fetched once with `npm pack` and decoded from
# their base64 data URL into OUT_DIR/maps. The scene: the main job's camera, three unit spheres
#   0 Ashikhmin-Shirley (88.9, 900), Fresnel (0.95, 0.64, 0.54), no shadowing
#   1 GGX (alpha 0.1, 0.4), tangent axis tilted, Smith shadowing on
#   2 Beckmann (alpha 0.3, 0.05), diffuse 0.2, F0 0.04, Smith shadowing on
# For every map and lobe count it runs `asg render` and collects, per variant, the error against the
# reference under the fitted SG light on object pixels (the method's own error), per object, and
# against the reference under the true map (the method plus the SG fit), into OUT_DIR/real-maps.md
# with the commit, device line and command.
set -euo pipefail
cd "$(dirname "$0")/.."

out=${1:-benches/results}
shift || true
maps=("$@")
[ ${#maps[@]} -gt 0 ] || maps=(park venice apartment night studio dawn sunset forest)
asg=${ASG:-target/release/asg}
size=${SIZE:-144x48}
lobes=${LOBES:-24}
work=${WORK_DIR:-target/real-maps}
name=${NAME:-real-maps}
w=${size%x*}
h=${size#*x}
mkdir -p "$out" "$work/maps"
[ -x "$asg" ] || cargo build --release --bin asg

fetch() { # name -> path of the decoded EXR
    local name=$1
    if [ -f "tests/data/hdri/$name.exr" ]; then
        echo "tests/data/hdri/$name.exr"
        return
    fi
    if [ ! -f "$work/maps/$name.exr" ]; then
        if [ ! -d "$work/maps/package" ]; then
            (cd "$work/maps" && npm pack @pmndrs/assets@1.7.0 >/dev/null && tar xzf pmndrs-assets-1.7.0.tgz)
        fi
        python3 - "$work/maps/package/hdri/$name.exr.js" "$work/maps/$name.exr" <<'EOF'
import base64, re, sys
text = open(sys.argv[1]).read()
m = re.search(r"data:[^;]*;base64,([A-Za-z0-9+/=]+)", text)
if not m:
    sys.exit(f"{sys.argv[1]}: no base64 data URL")
open(sys.argv[2], "wb").write(base64.b64decode(m.group(1)))
EOF
    fi
    echo "$work/maps/$name.exr"
}

scene() { # exr lobes -> scene JSON on stdout
    cat <<EOF
{
  "camera": {"eye": [0, -7.5, 1.2], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 18.92,
             "width": $w, "height": $h},
  "environment": {"exr": "$(realpath "$1")"},
  "sg_lobes": $2,
  "materials": [
    {"diffuse": [0.02, 0.02, 0.02], "specular": [1, 1, 1],
     "ndf": {"model": "ashikhmin-shirley", "nu": 88.9, "nv": 900},
     "fresnel": [0.95, 0.64, 0.54], "shadowing": false},
    {"diffuse": [0.02, 0.02, 0.02], "specular": [1, 1, 1], "ndf": {"model": "ggx", "ax": 0.1, "ay": 0.4},
     "fresnel": [0.95, 0.64, 0.54], "shadowing": true},
    {"diffuse": [0.2, 0.2, 0.2], "specular": [1, 1, 1], "ndf": {"model": "beckmann", "ax": 0.3, "ay": 0.05},
     "fresnel": [0.04, 0.04, 0.04], "shadowing": true}
  ],
  "objects": [
    {"sphere": {"center": [-2.2, 0, 0], "radius": 1}, "material": 0, "tangent_axis": [0, 0, 1]},
    {"sphere": {"center": [0, 0, 0], "radius": 1}, "material": 1, "tangent_axis": [0.5, 0, 1]},
    {"sphere": {"center": [2.2, 0, 0], "radius": 1}, "material": 2, "tangent_axis": [0, 0, 1]}
  ]
}
EOF
}

if [ "${FETCH_ONLY:-0}" = 1 ]; then
    [ $# -gt 0 ] || maps=(apartment bridge city dawn esplanade forest hall lab lobby night park sky
        studio sunrise sunset venice warehouse workshop)
    for m in "${maps[@]}"; do
        exr=$(fetch "$m")
        [ -f "$work/maps/$m.exr" ] || cp "$exr" "$work/maps/$m.exr"
        echo "$work/maps/$m.exr"
    done
    exit 0
fi

for m in "${maps[@]}"; do
    exr=$(fetch "$m")
    for n in $lobes; do
        dir="$work/$m-$n"
        mkdir -p "$dir"
        if [ "${REUSE:-0}" = 1 ] && [ -s "$dir/render.log" ]; then
            continue
        fi
        echo "real-maps: $m, $n SG lobes ($size) ..." >&2
        scene "$exr" "$n" >"$dir/scene.json"
        # shellcheck disable=SC2086
        "$asg" render --scene "$dir/scene.json" --out "$dir" ${RENDER_ARGS:-} >"$dir/render.log" 2>&1
    done
done

python3 - "$out" "$work" "$name" "$asg" "$size" "$lobes" "${RENDER_ARGS:-}" "${maps[@]}" <<'EOF'
import datetime, os, re, statistics, subprocess, sys
out, work, name, asg, size, lobes, extra, *maps = sys.argv[1:]
commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                       capture_output=True, text=True).stdout.strip()
rows, fits, device = [], {}, ""
for m in maps:
    for n in lobes.split():
        log = open(os.path.join(work, f"{m}-{n}", "render.log")).read()
        d = re.search(r"^device: (.*)$", log, re.M)
        device = d.group(1) if d else device
        f = re.search(r"fitted in ([0-9.]+)(m?s): rel L2 ([0-9.e+-]+)", log)
        secs = float(f.group(1)) / (1000.0 if f.group(2) == "ms" else 1.0)
        fits[(m, n)] = (float(f.group(3)), secs)
        for line in log.splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) < 9 or cells[0].startswith(("variant", "---")):
                continue
            # | variant | image vs true map | image vs SG light | objects vs true map | k objects
            # | objects vs SG light | k objects | time (host) | time (device) |
            k = (len(cells) - 7) // 2
            pct = lambda c: float(c.rstrip(" %")) if c.endswith("%") else None
            rows.append(dict(map=m, lobes=n, variant=cells[0], true_map=pct(cells[1]),
                             sg_img=pct(cells[2]), obj_true=pct(cells[3]),
                             per_true=[pct(c) for c in cells[4:4 + k]], obj=pct(cells[4 + k]),
                             per_obj=[pct(c) for c in cells[5 + k:5 + 2 * k]],
                             host=cells[-2], device=cells[-1]))
o = open(os.path.join(out, f"{name}.md"), "w")
p = lambda *a: print(*a, file=o)
p("# scripts/real-maps.sh\n")
p(f"- commit: `{commit}`" + (" (with uncommitted changes)" if dirty else ""))
p(f"- device: `{device or 'none (CPU only)'}`")
p(f"- command: `SIZE={size} LOBES=\"{lobes}\" NAME={name} scripts/real-maps.sh {out} {' '.join(maps)}`"
  + (f" with RENDER_ARGS=\"{extra}\"" if extra else "") + f", asg = `{asg}`; renders in `{work}`")
p(f"- date: `{datetime.datetime.utcnow():%Y-%m-%d %H:%M:%S} UTC`\n")
p("Relative L2 error on object pixels per sphere (0 Ashikhmin–Shirley, 1 GGX, 2 Beckmann) against")
p("the reference under the true map (what a user sees: the SG fit's error and the method's) and")
p("against the reference under the fitted SG light (the method's own error). `time`: device time")
p("for GPU rows, host time for CPU rows (the references' host times are in the last table).\n")
p("| map | SG lobes | SG fit rel L2 (fit time) | variant | AS vs true map | GGX | Beckmann | AS vs SG light | GGX | Beckmann | time |")
p("|---|---|---|---|---|---|---|---|---|---|---|")
fmt = lambda xs: " | ".join("—" if x is None else f"{x:.2f} %" for x in xs)
for r in rows:
    if r["variant"].startswith("reference"):
        continue
    fit, t = fits[(r["map"], r["lobes"])]
    p(f"| {r['map']} | {r['lobes']} | {fit:.3f} ({t:.1f} s) | {r['variant']} | {fmt(r['per_true'])} "
      f"| {fmt(r['per_obj'])} | {r['device'] if r['device'] not in ('—', '-') else r['host']} |")
p("\nOver maps × spheres, per variant and lobe count:\n")
p("| variant | SG lobes | vs true map: median | worst | vs SG light: median | worst |")
p("|---|---|---|---|---|---|")
for v in dict.fromkeys(r["variant"] for r in rows if not r["variant"].startswith("reference")):
    for n in lobes.split():
        at = [r for r in rows if r["variant"] == v and r["lobes"] == n]
        xt = [x for r in at for x in r["per_true"] if x is not None]
        xs = [x for r in at for x in r["per_obj"] if x is not None]
        if xs and xt:
            p(f"| {v} | {n} | {statistics.median(xt):.2f} % | {max(xt):.2f} % "
              f"| {statistics.median(xs):.2f} % | {max(xs):.2f} % |")
p("\nReference renders (f64 quadrature, every pixel), host time:\n")
p("| map | SG lobes | variant | time | object pixels: true map vs SG light |")
p("|---|---|---|---|---|")
for r in rows:
    if r["variant"].startswith("reference"):
        obj = f"{r['obj']:.2f} %" if r["obj"] is not None else "—"
        p(f"| {r['map']} | {r['lobes']} | {r['variant']} | {r['host']} | {obj} |")
o.close()
print(open(os.path.join(out, f"{name}.md")).read())
EOF
