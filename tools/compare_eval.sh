#!/usr/bin/env bash
# Whether a change moved any figure: `navmem eval --json` of every agent of Table 1 from
# a release build of REV and of the working tree, on the same episodes and seeds, compared
# to the last digit (agent names and the "privileged" list aside).
#
#   tools/compare_eval.sh REV [SAMPLE=300] [SEEDS=2]
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:?usage: tools/compare_eval.sh REV [SAMPLE] [SEEDS]}
sample=${2:-300}
seeds=${3:-2}
work=$(mktemp -d)
trap 'git worktree remove --force "$work/old" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
cargo build --release --locked --quiet
cp target/release/navmem "$work/new"
git worktree add --quiet --detach "$work/old" "$rev"
# The same target folder: only the workspace's crates are built again for REV.
target="$PWD/target"
(cd "$work/old" && CARGO_TARGET_DIR="$target" cargo build --release --locked --quiet)
cp target/release/navmem "$work/old_navmem"
cargo build --release --locked --quiet
export NAVMEM_HOME="$PWD"
status=0
for agent in random oracle baseline control memory planner pose-memory; do
  for v in old_navmem new; do
    "$work/$v" eval --agent "$agent" --split test --sample "$sample" --seeds "$seeds" \
      --alone --json >"$work/$agent.$v.json"
  done
  python3 - "$work/$agent.old_navmem.json" "$work/$agent.new.json" "$agent" <<'PY' || status=1
import json, sys


def figures(v):
    """The JSON without the names of the agent (the privileged suffix may differ)."""
    if isinstance(v, dict):
        return {k: figures(x) for k, x in v.items() if k not in ("agent", "privileged")}
    if isinstance(v, list):
        return [figures(x) for x in v]
    return v


old, new = (json.load(open(p)) for p in sys.argv[1:3])
same = figures(old) == figures(new)
o = new["overall"]
print(f"{sys.argv[3]:12s} {'identical' if same else 'DIFFERENT'}: Success {o['success']:.2f} SPL {o['spl']:.4f} ({o['episodes']} episodes, seeds {new['seeds']})")
sys.exit(0 if same else 1)
PY
done
exit $status
