#!/usr/bin/env bash
# Release check (run by .ci/run after the tests): what a stranger gets from `pip install`.
#  1. build the sdist and the wheel from the checkout (python -m build: whatever the build
#     backend in pyproject.toml is), and a second wheel from the sdist;
#  2. the two wheels hold the same files with the same contents (RECORD aside);
#  3. the wheel (not the checkout, not editable) goes into a fresh virtual environment, used
#     from a temporary folder: `ntc --version`, `ntc doctor`, `npe2 validate`, `ntc demo`
#     headless, and a GUI smoke test (scripts/release_smoke_gui.py) under Xvfb that opens the
#     dock widget and the sample through the npe2 manifest.
# Usage: bash scripts/check_release.sh   (PYTHON: the interpreter with `build`, default .venv's)
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-${NTC_VENV:-$REPO/.venv}/bin/python}
[ -x "$PY" ] || PY=python3
WORK=$(mktemp -d "${TMPDIR:-/tmp}/ntc-release.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
t0=$(date +%s)
say() { echo "[check_release $(( $(date +%s) - t0 ))s] $*"; }

# -- 1. build ---------------------------------------------------------------------------------
# a clean copy of the tracked files: build outputs or untracked files of the checkout must not
# reach the distributions
SRC=$WORK/src
mkdir -p "$SRC"
git -C "$REPO" ls-files -z | tar -C "$REPO" --null -T - -cf - | tar -C "$SRC" -xf -
export SOURCE_DATE_EPOCH=${SOURCE_DATE_EPOCH:-$(git -C "$REPO" log -1 --format=%ct)}
say "building the sdist and the wheel ($("$PY" -m build --version))"
"$PY" -m build --sdist --wheel --outdir "$WORK/dist" "$SRC" > "$WORK/build.log" 2>&1 || { tail -40 "$WORK/build.log"; exit 1; }
SDIST=$(ls "$WORK"/dist/*.tar.gz)
WHEEL=$(ls "$WORK"/dist/*.whl)
say "built $(basename "$SDIST") and $(basename "$WHEEL")"
mkdir -p "$WORK/unpacked"
tar -xzf "$SDIST" -C "$WORK/unpacked"
SDIST_DIR=$(ls -d "$WORK"/unpacked/*/)
"$PY" -m build --wheel --outdir "$WORK/dist-from-sdist" "$SDIST_DIR" > "$WORK/build2.log" 2>&1 || { tail -40 "$WORK/build2.log"; exit 1; }
WHEEL2=$(ls "$WORK"/dist-from-sdist/*.whl)

# -- 2. the sdist builds the same wheel --------------------------------------------------------
"$PY" - "$WHEEL" "$WHEEL2" <<'PYEOF'
import hashlib, os, shutil, subprocess, sys, tempfile, zipfile

def contents(path):
    """{name: sha256} of a wheel's files; RECORD (hashes + sizes of the rest) is left out, and a
    compiled extension is hashed without its debug sections (they name the build folder)."""
    out = {}
    strip = shutil.which("strip")
    with zipfile.ZipFile(path) as z:
        for info in z.infolist():
            if info.is_dir() or info.filename.endswith(".dist-info/RECORD"):
                continue
            data = z.read(info)
            if strip and info.filename.endswith((".so", ".pyd", ".dylib")):
                with tempfile.NamedTemporaryFile(delete=False) as f:
                    f.write(data)
                subprocess.run([strip, "--strip-debug", f.name], check=True)
                data = open(f.name, "rb").read()
                os.unlink(f.name)
            out[info.filename] = hashlib.sha256(data).hexdigest()
    return out

a, b = (contents(p) for p in sys.argv[1:3])
if os.path.basename(sys.argv[1]) != os.path.basename(sys.argv[2]):
    sys.exit(f"wheel names differ: {sys.argv[1]} vs {sys.argv[2]}")
only_a, only_b = sorted(set(a) - set(b)), sorted(set(b) - set(a))
differ = sorted(n for n in set(a) & set(b) if a[n] != b[n])
if only_a or only_b or differ:
    sys.exit(f"the sdist builds another wheel: only in the checkout's {only_a}, only in the sdist's {only_b}, "
             f"different contents {differ}")
print(f"the sdist builds the same wheel: {len(a)} files, same contents")
for need in ("napari_tissue_cartography/napari.yaml", "napari_tissue_cartography/__init__.pyi",
             "napari_tissue_cartography/_version.py"):
    if need not in a:
        sys.exit(f"the wheel lacks {need}")
PYEOF

# -- 3. a clean virtual environment with only the wheel ---------------------------------------
BASE_PY=$("$PY" -c 'import sys; print(getattr(sys, "_base_executable", sys.executable))')
say "fresh virtual environment ($BASE_PY)"
"$BASE_PY" -m venv "$WORK/venv"
V=$WORK/venv/bin
quiet() { grep -v "^WARNING: Location" || true; }  # pip's notes on index folders this machine lacks
"$V/python" -m pip install -q --upgrade pip 2>&1 | quiet
# the wheel with its Qt extra; pytest + pytest-qt only to run the smoke test
"$V/python" -m pip install -q "$WHEEL[all]" "pytest>=8" "pytest-qt>=4.4" 2>&1 | quiet
RUN=$WORK/run
mkdir -p "$RUN"
cd "$RUN"
unset PYTHONPATH
export NTC_SHARED_DATA="$RUN/no-data"   # the installed package must not need the checkout's data

where=$("$V/python" -c 'import napari_tissue_cartography as m; print(m.__file__)')
case "$where" in
  "$WORK/venv/"*) say "imports from the wheel: $where" ;;
  *) echo "napari_tissue_cartography imported from $where, not from the clean venv"; exit 1 ;;
esac
if "$V/python" -m pip show -f napari-tissue-cartography | grep -q "__editable__"; then
  echo "the package is installed editable"; exit 1
fi
want=$("$V/python" -c 'from importlib.metadata import version; print(version("napari-tissue-cartography"))')
got=$("$V/ntc" --version)
[ "$got" = "napari-tissue-cartography $want" ] || { echo "ntc --version says '$got', want $want"; exit 1; }
say "$got"
env -u DISPLAY -u WAYLAND_DISPLAY "$V/ntc" doctor > doctor.txt
grep -q "^napari-tissue-cartography: $want$" doctor.txt && grep -q "^opengl: no display$" doctor.txt \
  || { cat doctor.txt; echo "ntc doctor: unexpected report"; exit 1; }

say "npe2 validate"
"$V/npe2" validate napari-tissue-cartography --imports

say "ntc demo, headless"
env -u DISPLAY -u WAYLAND_DISPLAY "$V/ntc" demo --out demo --size 128 --no-show > demo.log 2>&1 \
  || { cat demo.log; exit 1; }
for f in embryo_mesh_uv.obj embryo_projection.tif nuclei_measurements.csv summary.json; do
  [ -s "demo/$f" ] || { cat demo.log; echo "ntc demo did not write $f"; exit 1; }
done
"$V/python" - <<'PYEOF'
import json
s = json.load(open("demo/summary.json"))
assert s["mesh_faces"] > 1000 and s["n_nuclei"] > 50, s
assert abs(s["projection_area_um2"] / s["mesh_area_um2"] - 1) < 0.05, s
print(f"demo: {s['mesh_vertices']} vertices, {s['n_nuclei']} nuclei, projection area within "
      f"{abs(s['projection_area_um2'] / s['mesh_area_um2'] - 1):.1%} of the mesh's")
PYEOF

say "GUI smoke test from the installed package (Xvfb)"
cp "$REPO/scripts/release_smoke_gui.py" "$RUN/test_release_smoke_gui.py"
XVFB=""
if [ -z "${DISPLAY:-}" ]; then
  command -v xvfb-run >/dev/null || { echo "xvfb-run is needed for the GUI smoke test"; exit 1; }
  XVFB="xvfb-run -a"
fi
$XVFB "$V/python" -m pytest -q -p no:cacheprovider --rootdir "$RUN" "$RUN/test_release_smoke_gui.py"
say "release check passed"
