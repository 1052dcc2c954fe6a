#!/usr/bin/env bash
# Mutation testing of the Python layer with mutmut 3 (see docs/development/mutation.md).
#
#   tools/mutation.sh                 # run (incrementally) and print the surviving mutants
#   tools/mutation.sh --fresh         # forget earlier results and start from scratch
#   tools/mutation.sh 'qzsfric.element.*'   # only the mutants matching these names
#   MUTATION_JOBS=1 tools/mutation.sh # parallel mutant workers (default 2)
#   MUTATION_BUDGET=1800 tools/mutation.sh  # stop after 30 min (default 60; rerun to go on)
#
# Needs: `pip install mutmut` (3.x; a development tool, not a project dependency) and the
# compiled extension python/qzsfric/_core.abi3.so (tools-local/build_ext.sh or maturin develop).
#
# mutmut 3 imports mutated code from mutants/, mutants/src or mutants/source only, so the
# package is staged as build/mutation/src/qzsfric (with the extension) next to copies of
# tests/ and pyproject.toml, and mutmut runs there. Results persist in build/mutation/mutants/,
# so a second run only re-tests mutants whose function or covering tests changed.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
stage="$root/build/mutation"
jobs="${MUTATION_JOBS:-2}"

if [[ "${1:-}" == "--fresh" ]]; then
    shift
    rm -rf "$stage"
fi

python3 -c "import mutmut" 2>/dev/null || {
    echo "mutmut is not installed: pip install 'mutmut>=3.10,<4'" >&2
    exit 2
}
ext=("$root"/python/qzsfric/_core*.so)
[[ -e "${ext[0]}" ]] || {
    echo "no compiled extension in python/qzsfric/: build it first (maturin develop -r)" >&2
    exit 2
}

# Stage: a fresh copy of the sources and tests whenever they changed (cp -p keeps mtimes, which
# mutmut uses to tell unmutated copies from mutated ones).
mkdir -p "$stage/src"
sync_dir() { # src dst
    rm -rf "$2.new"
    cp -rp "$1" "$2.new"
    find "$2.new" -name __pycache__ -prune -exec rm -rf {} +
    if [[ -d "$2" ]] && diff -rq "$2" "$2.new" >/dev/null 2>&1; then
        rm -rf "$2.new"
    else
        rm -rf "$2"
        mv "$2.new" "$2"
    fi
}
sync_dir "$root/python/qzsfric" "$stage/src/qzsfric"
sync_dir "$root/tests" "$stage/tests"
cp -p "$root/pyproject.toml" "$stage/pyproject.toml"
cd "$stage"
# The installed qzsfric (if any) and a PYTHONPATH to the worktree must not shadow the mutants.
unset PYTHONPATH
export RAYON_NUM_THREADS=1 OMP_NUM_THREADS=1 MPLBACKEND=Agg
# The 30-digit mpmath references of the Rust friction element take 3 of the selection's 4
# minutes and check Rust numerics, not the Python layer; every surviving mutant of a function
# they reach (Isolator.__post_init__ is reached by every test) would pay for them again.
# Deselected through PYTEST_ADDOPTS (which mutmut does not fingerprint, so changing this list
# keeps earlier results) for the stats, clean and mutant runs alike.
export PYTEST_ADDOPTS="--deselect=tests/test_element.py::test_fourier_coefficients_match_30_digit_quadrature --deselect=tests/test_element.py::test_derivatives_against_30_digit_central_differences ${PYTEST_ADDOPTS:-}"
start=$(date +%s)
# One mutmut run over all configured modules (fast mutants first, as mutmut orders them): naming
# mutants on the command line makes mutmut re-test them even when it has a result, and every
# run starts with a clean run of the covering tests, so a run per module would cost more.
# MUTATION_BUDGET (seconds, default 3600) interrupts the run as Ctrl-C would; the next run
# continues with the mutants not yet checked.
budget="${MUTATION_BUDGET:-3600}"
timeout -s INT -k 60 "$budget" nice -n 15 python3 -m mutmut run --max-children "$jobs" "$@" || true
echo "mutmut wall time: $(($(date +%s) - start)) s"

echo
echo "== per-module counts (killed / survived / timeout / no tests / other) =="
python3 "$root/tools/mutation_summary.py" "$stage"
echo
echo "== surviving mutants, with the changed line (full diff: cd build/mutation && mutmut show NAME) =="
python3 "$root/tools/mutation_summary.py" "$stage" --survivors
