#!/usr/bin/env bash
# Fails when a dependency shared by the workspace's test build and the Python extension's
# build is resolved with different features in the two. maturin builds the extension as
# one package, so any such difference makes it compile that crate (and all above it:
# burn, the workspace) a second time, ~20 minutes on 2 cores. The fix is a line in
# python/Cargo.toml's list of unified features.
set -euo pipefail
cd "$(dirname "$0")/.."

features_of() {
  cargo tree --locked --prefix none -f '{p}|{f}' "$@" | sed 's/ (\*)//; s/ (proc-macro)//' | sort -u
}
workspace=$(mktemp)
python=$(mktemp)
trap 'rm -f "$workspace" "$python"' EXIT
features_of --workspace -e normal,build,dev >"$workspace"
features_of -p navmem-python -e normal,build >"$python"

python3 - "$workspace" "$python" <<'EOF'
import sys


def features(path):
    """package and version -> the feature sets it is built with (host and target)."""
    out = {}
    for line in open(path):
        if "|" not in line:
            continue
        package, feats = line.rstrip("\n").split("|", 1)
        out.setdefault(" ".join(package.split()[:2]), set()).add(feats)
    return out


workspace, python = (features(p) for p in sys.argv[1:3])
differ = [p for p in sorted(python) if p in workspace and workspace[p] != python[p]]
for p in differ:
    print(f"{p}: workspace {sorted(workspace[p])}, python {sorted(python[p])}")
if differ:
    sys.exit(f"{len(differ)} shared dependencies differ in features: add them to python/Cargo.toml")
print("python/Cargo.toml: every shared dependency has the workspace's features")
EOF
