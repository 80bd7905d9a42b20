#!/usr/bin/env bash
# Checks the packaging in docker/ as far as this machine allows, and says plainly what it could
# not check. No container engine is assumed: nothing here builds or runs an image.
#   - the Dockerfile's build command is CI's (`cargo build --release --locked`) and it succeeds here
#   - the binary has the subcommands the image and manifests call (serve, healthcheck, run, merge)
#   - docker/k8s renders with `kubectl kustomize` (or, without kubectl, every YAML file parses)
#   - docker/compose.yaml passes `docker compose config` (or `docker-compose config`)
#   - docker/prometheus.yml passes `promtool check config`
# Exit status: 1 when a check that ran failed; checks that could not run are listed, not failed.
set -uo pipefail
cd "$(dirname "$0")/.." || exit 1

failed=()
skipped=()
passed=()
ok() { passed+=("$1"); echo "PASS: $1"; }
bad() { failed+=("$1"); echo "FAIL: $1"; }
skip() { skipped+=("$1"); echo "NOT RUN: $1"; }

# 1. The Dockerfile builds with exactly CI's flags, and that build works on this tree.
if grep -q 'cargo build --release --locked' docker/Dockerfile &&
  grep -q -- '--release --locked' .ci/run; then
  ok "Dockerfile and CI both build with --release --locked"
else
  bad "Dockerfile build command differs from CI's (--release --locked)"
fi
if cargo build --release --locked --quiet; then
  ok "cargo build --release --locked (the Dockerfile's builder step) on this tree"
else
  bad "cargo build --release --locked"
fi
bin="${CARGO_TARGET_DIR:-target}/release/skycover"
for sub in run merge healthcheck serve; do
  if [[ -x "$bin" ]] && "$bin" "$sub" --help >/dev/null 2>&1; then
    ok "skycover $sub exists (used by the image or the manifests)"
  else
    bad "skycover $sub is missing from this build (the image or the manifests call it; serve comes from the service branch)"
  fi
done
for base in debian:bookworm-slim rust:1-bookworm; do
  grep -q "FROM $base" docker/Dockerfile && ok "Dockerfile uses $base" || bad "Dockerfile lacks $base"
done
grep -q '^USER 10001' docker/Dockerfile && ok "Dockerfile runs as a non-root user" || bad "Dockerfile USER"
skip "docker build / docker run (no container engine on this machine)"
if command -v hadolint >/dev/null; then
  hadolint docker/Dockerfile && ok "hadolint docker/Dockerfile" || bad "hadolint docker/Dockerfile"
else
  skip "hadolint (not installed)"
fi

# 2. Every YAML file parses.
if python3 -c 'import yaml' 2>/dev/null; then
  if python3 - <<'PY'; then
import glob, sys, yaml
bad = 0
for f in sorted(glob.glob("docker/*.yaml") + glob.glob("docker/*.yml") + glob.glob("docker/k8s/*.yaml")):
    try:
        docs = [d for d in yaml.safe_load_all(open(f)) if d is not None]
        print(f"  parsed {f}: {len(docs)} document(s)")
    except Exception as e:
        print(f"  {f}: {e}"); bad = 1
sys.exit(bad)
PY
    ok "every YAML file under docker/ parses (python3 yaml)"
  else
    bad "YAML parse"
  fi
else
  skip "YAML parse (python3 yaml missing)"
fi

# 3. Kubernetes manifests.
if command -v kubectl >/dev/null; then
  if out=$(kubectl kustomize docker/k8s 2>&1); then
    kinds=$(echo "$out" | grep '^kind:' | sort | tr '\n' ' ')
    ok "kubectl kustomize docker/k8s renders: $kinds"
    for want in "kind: Deployment" "kind: Service" "kind: HorizontalPodAutoscaler" "kind: Job" \
      "completionMode: Indexed" "apiVersion: autoscaling/v2" "path: /healthz" "path: /readyz" \
      'JOB_COMPLETION_INDEX)/4' "runAsNonRoot: true" "name: skycover-redis" \
      "value: redis://skycover-redis:6379/0"; do
      echo "$out" | grep -qF -- "$want" && ok "rendered manifests contain '$want'" ||
        bad "rendered manifests lack '$want'"
    done
    # completions must equal the shard count in --shard=$(JOB_COMPLETION_INDEX)/N.
    n=$(echo "$out" | sed -n 's/.*completions: \([0-9]*\).*/\1/p' | head -1)
    echo "$out" | grep -qF -- "JOB_COMPLETION_INDEX)/$n" && ok "Job completions ($n) == shard count" ||
      bad "Job completions ($n) differs from the --shard count"
  else
    bad "kubectl kustomize docker/k8s: $out"
  fi
  skip "kubectl apply / server-side validation (no Kubernetes cluster here)"
else
  skip "kubectl kustomize (kubectl not installed; the YAML parse above is all that was checked)"
fi

# 4. Compose.
if docker compose version >/dev/null 2>&1; then
  docker compose -f docker/compose.yaml config -q && ok "docker compose config" || bad "docker compose config"
elif command -v docker-compose >/dev/null; then
  if docker-compose -f docker/compose.yaml config -q; then
    ok "docker-compose ($(docker-compose version --short 2>/dev/null)) config"
  else
    bad "docker-compose config"
  fi
  skip "docker compose v2 config (the compose plugin is not installed; checked with docker-compose v1)"
else
  skip "docker compose config (neither the compose plugin nor docker-compose is installed)"
fi

# 5. Prometheus.
if command -v promtool >/dev/null; then
  # The scrape token file exists only inside the container: check a copy pointing at a stand-in.
  promdir="$(mktemp -d)"
  : >"$promdir/metrics-token"
  sed "s|/run/secrets/skycover-metrics-token|$promdir/metrics-token|" docker/prometheus.yml >"$promdir/prometheus.yml"
  promtool check config "$promdir/prometheus.yml" && ok "promtool check config docker/prometheus.yml" ||
    bad "promtool check config"
  rm -rf "$promdir"
else
  skip "promtool check config (apt-get install -y prometheus)"
fi

# 6. Shell scripts.
for f in scripts/*.sh scripts/*.sbatch; do
  bash -n "$f" && ok "bash -n $f" || bad "bash -n $f"
done
if command -v shellcheck >/dev/null; then
  shellcheck -S warning scripts/*.sh scripts/*.sbatch && ok "shellcheck" || bad "shellcheck"
else
  skip "shellcheck (not installed)"
fi

echo
echo "passed: ${#passed[@]}, failed: ${#failed[@]}, not run: ${#skipped[@]}"
for s in "${skipped[@]}"; do echo "  not run: $s"; done
for f in "${failed[@]}"; do echo "  FAILED: $f"; done
[[ ${#failed[@]} -eq 0 ]]
