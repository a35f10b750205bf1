#!/usr/bin/env bash
# Builds the otoc wheel as a user would (python3 -m build --no-isolation: the
# package's PEP 517 backend, with the extension that CMake built in this tree)
# from a copy of python/, and installs it in a fresh venv that sees Debian's
# packages (--system-site-packages), from no package index.
#   install_wheel.sh PYTHON PACKAGE_DIR EXTENSION WORK_DIR
set -euo pipefail
python=$1 package=$2 extension=$3 work=$4
rm -rf "$work/pkg" "$work/dist" "$work/venv"
mkdir -p "$work/pkg"
# A copy, so that the build writes nothing into the source tree.
tar -C "$package" --exclude=./build --exclude=./dist --exclude='*.egg-info' \
  --exclude=__pycache__ -cf - . | tar -C "$work/pkg" -xf -
OTOC_EXTENSION=$extension "$python" -m build --no-isolation --wheel --outdir "$work/dist" \
  "$work/pkg" >"$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
"$python" -m venv --system-site-packages "$work/venv"
"$work/venv/bin/python" -m pip install --no-index --quiet "$work"/dist/otoc-*.whl
"$work/venv/bin/python" -c 'import otoc; print("installed", otoc.__version__, "at", otoc.__file__)'
# The venv's own Jupyter kernel "python3", which notebooks executed from it use
# (without it they would run on the system's interpreter, without otoc).
"$work/venv/bin/python" -m ipykernel install --sys-prefix --name python3 >/dev/null
