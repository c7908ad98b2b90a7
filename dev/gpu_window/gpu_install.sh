#!/usr/bin/env bash
# Install the carries of a wheel set (gpu_wheels.py prepare, beside this file) here and not installed yet,
# offline, with the `python3` on PATH: each into a folder of its own under the site, <site>/carry-N (pip's
# --target --upgrade replaces a folder an earlier install made, bin/ among them, so two carries never
# share one), recorded in <site>/installed.txt, so a later call skips it. The GL loaders a carry brings
# (<carry>/gl/*.deb) are unpacked into / when the system has no libEGL (the lent machine, as root).
#
#   bash dev/gpu_window/gpu_install.sh [--wheels DIR] [--site DIR]     # defaults .whl and .gpu-site
#
# Exit 0: every carry of the set is installed; 3: carries are still to come (it names them: carry each in
# a call of its own); 2: bad arguments or no wheel set; 1: an install failed.
set -euo pipefail

die() { echo "gpu_install.sh: error: $*" >&2; exit 2; }
wheels=.whl
site=.gpu-site
while [ "$#" -gt 0 ]; do
  case "$1" in
    --wheels) [ "$#" -ge 2 ] || die "--wheels needs a value"; wheels="$2"; shift 2 ;;
    --site) [ "$#" -ge 2 ] || die "--site needs a value"; site="$2"; shift 2 ;;
    -h | --help) sed -n '2,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (valid: --wheels DIR, --site DIR)" ;;
  esac
done

# The set's manifest: beside the carries here, or in any carry (each holds a copy).
manifest=""
for candidate in "$wheels/manifest.json" "$wheels"/carry-*/manifest.json; do
  if [ -f "$candidate" ]; then manifest="$candidate"; break; fi
done
[ -n "$manifest" ] || die "no wheel set in '$wheels': expected $wheels/carry-N/manifest.json (dev/gpu_window/gpu_wheels.py prepare)"
set_id="$(sha256sum "$manifest" | cut -c1-16)"
mapfile -t carries < <(python3 -c 'import json, sys; print(*(c["name"] for c in json.load(open(sys.argv[1]))["carries"]), sep="\n")' "$manifest")
mkdir -p "$site"
record="$site/installed.txt"
touch "$record"

installed() { grep -qx "$set_id $1" "$record"; }

for carry in "${carries[@]}"; do
  folder="$wheels/$carry"
  if installed "$carry"; then echo "gpu_install: $carry installed already"; continue; fi
  [ -d "$folder" ] || continue
  if [ -f "$folder/manifest.json" ] && [ "$(sha256sum "$folder/manifest.json" | cut -c1-16)" != "$set_id" ]; then
    die "$folder belongs to another wheel set than $manifest; prepare one set and carry its folders"
  fi
  start=$EPOCHREALTIME
  shopt -s nullglob
  whl=("$folder"/*.whl)
  debs=("$folder"/gl/*.deb)
  shopt -u nullglob
  rm -rf "${site:?}/$carry"
  if [ "${#whl[@]}" -gt 0 ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$site/$carry" \
      "${whl[@]}" || { echo "gpu_install.sh: error: pip could not install $folder" >&2; exit 1; }
  fi
  if [ "${#debs[@]}" -gt 0 ]; then
    if ldconfig -p 2>/dev/null | grep -q 'libEGL\.so\.1 '; then
      echo "gpu_install: the system has libEGL; the ${#debs[@]} GL packages of $carry are not unpacked"
    elif [ "$(id -u)" -eq 0 ]; then
      for deb in "${debs[@]}"; do dpkg -x "$deb" /; done
      ldconfig
      echo "gpu_install: unpacked ${#debs[@]} GL packages into / (the device README's recipe)"
    else
      echo "gpu_install: warning: no libEGL here and not root: the GL packages of $carry are not unpacked" >&2
    fi
  fi
  echo "$set_id $carry" >>"$record"
  seconds=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$start" "$EPOCHREALTIME")
  echo "gpu_install: $carry: ${#whl[@]} wheels, $(du -sm "$folder" | cut -f1) MiB, installed in $seconds s"
done

left=()
for carry in "${carries[@]}"; do installed "$carry" || left+=("$carry"); done
if [ "${#left[@]}" -gt 0 ]; then
  echo "gpu_install: ${#left[@]} of ${#carries[@]} carries still to install: ${left[*]}. Call again carrying $wheels/${left[0]}."
  exit 3
fi
echo "gpu_install: all ${#carries[@]} carries of the set are installed in $site"
