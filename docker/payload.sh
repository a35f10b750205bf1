#!/usr/bin/env bash
# What the image's runtime stage takes, from built executables: OUT/bin with otoc and
# otoc-server stripped, OUT/runtime-packages (the Debian packages that own every shared
# library they load, so that the runtime stage installs exactly those, nothing listed by
# hand) and OUT/static (the dashboard with its one npm package, uPlot). Run by
# docker/Dockerfile's build stage, and by .ci/run on its host build's executables.
#   docker/payload.sh BIN_DIR STATIC_DIR OUT
set -euo pipefail
bin=${1:?usage: docker/payload.sh BIN_DIR STATIC_DIR OUT} static=${2:?} out=${3:?}
mkdir -p "$out/bin" "$out/static"
for b in otoc otoc-server; do
  [[ -x $bin/$b ]] || { echo "payload: $bin/$b missing" >&2; exit 1; }
  strip -o "$out/bin/$b" "$bin/$b"
done
ldd "$out"/bin/* | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | sort -u | while read -r lib; do
  real=$(readlink -f "$lib")
  for p in "$lib" "$real" "${real#/usr}" "/usr$lib"; do
    if pkg=$(dpkg -S "$p" 2>/dev/null); then echo "${pkg%%:*}"; break; fi
  done
done | sed 's/,.*//' | sort -u >"$out/runtime-packages"
[[ -s $out/runtime-packages ]] || { echo "payload: no runtime packages found" >&2; exit 1; }
echo "payload: runtime packages: $(tr '\n' ' ' <"$out/runtime-packages")"
tar -C "$static" -c --exclude=./node_modules --exclude=./package.json --exclude=./package-lock.json . \
  | tar -x -C "$out/static"
if [[ -d $static/node_modules/uplot ]]; then
  mkdir -p "$out/static/node_modules"
  cp -a "$static/node_modules/uplot" "$out/static/node_modules/"
fi
