#!/usr/bin/env bash
# The one entry point on a fresh machine: creates .venv with exactly the tested dependency set
# (requirements.lock), picks a headless GL backend (Debian packages if none works), then runs the
# main job or the tests.
#   bash run.sh reproduce [--full] [...]   generate, train, evaluate, write the report and replays
#   bash run.sh test [pytest args]         the test suite (headless, a few minutes)
#   bash run.sh newest [pytest args]       the tests on the newest versions pyproject allows
#                                          (separate .venv-newest): finds dependency drift
#   bash run.sh vision [pytest args]       .venv-vision: the lock with torchvision (chapter 2's
#                                          detector); runs its tests unless given others
#   bash run.sh lock [pip specs]           rewrite requirements.lock from a fresh resolve
#                                          (e.g. `bash run.sh lock mujoco==4.0.1`)
set -euo pipefail
cd "$(dirname "$0")"
LOCK=requirements.lock
# PyTorch: these machines carry the CPU build torch 2.13.0 on disk, which pip takes for this exact
# pin (an unpinned torch would pull a newer multi-GB CUDA build); pyproject keeps the range open.
TORCH="torch==2.13.0"
# Chapter 2's detector needs torchvision, and no torchvision loads beside the CPU-only 2.13.0
# ("operator torchvision::nms does not exist"). The disk also carries torch 2.14.1 with
# torchvision 0.29.1 for Python 3.11: a CUDA build, 5.5 GB in a venv, so it lives in its own
# .venv-vision (bash run.sh vision) and the default set-up and CI stay at 2.5 GB.
VISION_TORCH="torch==2.14.1 torchvision==0.29.1"
# The tracker's MOTA and IDF1 (motmetrics, with what it pulls in: the versions it was tested with)
VISION_EXTRA="motmetrics==1.4.0 pandas==3.1.2 python-dateutil==4.0.0 tzdata==2026.6 xmltodict==1.1.1"

say() { echo "set-up: $*" >&2; }

pip_quiet() {  # pip into venv $1 with its output in $1/setup.log, shown only when it fails
  local venv="$1"; shift
  if ! "$venv/bin/python" -m pip "$@" >>"$venv/setup.log" 2>&1; then
    tail -n 40 "$venv/setup.log" >&2
    echo "set-up: pip $* failed; the whole log is $venv/setup.log" >&2
    exit 1
  fi
}

need_disk() {  # need_disk DIR GB: stop with a clear message unless DIR's disk has GB free
  local dir="$1" gb="$2" free
  mkdir -p "$dir"
  free=$(df -Pk "$dir" | awk 'NR == 2 {print int($4 / 1048576)}')
  if [ "$free" -lt "$gb" ]; then
    say "error: installing into $dir needs about $gb GB of free disk; $(df -Ph "$dir" | awk 'NR == 2 {print $4}') is free there"
    exit 1
  fi
}

make_venv() {  # make_venv DIR: a venv with a current pip
  if [ ! -x "$1/bin/python" ]; then
    python3 -m venv "$1"
    say "created $1 ($("$1/bin/python" -V))"
  fi
  : >"$1/setup.log"
  pip_quiet "$1" install --upgrade pip
}

probe_gl() {  # succeeds when MuJoCo can render offscreen with backend $2 in venv $1
  MUJOCO_GL="$2" "$1/bin/python" - <<'PYEOF' >/dev/null 2>&1
import mujoco
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
with mujoco.Renderer(model, 16, 16) as renderer:
    renderer.update_scene(mujoco.MjData(model))
    renderer.render()
PYEOF
}

choose_gl() {  # export a MUJOCO_GL that renders headless in venv $1
  local venv="$1" gl
  if [ -n "${MUJOCO_GL:-}" ] && probe_gl "$venv" "$MUJOCO_GL"; then
    say "MuJoCo GL backend: $MUJOCO_GL (from MUJOCO_GL)"; return
  fi
  for gl in egl osmesa; do
    if probe_gl "$venv" "$gl"; then
      export MUJOCO_GL="$gl"; say "MuJoCo GL backend: $gl (override with MUJOCO_GL=...)"; return
    fi
  done
  if command -v apt-get >/dev/null 2>&1; then
    local sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"
    say "installing headless GL from Debian (libegl1 libgl1 libosmesa6)"
    $sudo apt-get update -qq >/dev/null && $sudo apt-get install -y -qq libegl1 libgl1 libosmesa6 >/dev/null
    for gl in egl osmesa; do
      if probe_gl "$venv" "$gl"; then export MUJOCO_GL="$gl"; say "MuJoCo GL backend: $gl"; return; fi
    done
  fi
  say "warning: no headless GL backend works; rendering tests will be skipped"
  export MUJOCO_GL=egl
}

locked_venv() {  # locked_venv DIR GB LABEL REQS [PINS...]: DIR holds the requirements file REQS
  # (+ PINS) and this package (editable), reinstalled when the lock or pyproject changes
  local venv="$1" gb="$2" label="$3" reqs="$4"; shift 4
  local stamp="$venv/.canny-twin-installed" want
  want="$(cat "$LOCK" pyproject.toml | sha256sum | cut -d' ' -f1)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    say "$venv already holds $label"
  else
    need_disk "$venv" "$gb"
    make_venv "$venv"
    say "installing $label into $venv"
    pip_quiet "$venv" install -r "$reqs" "$@"
    pip_quiet "$venv" install --no-deps -e .
    pip_quiet "$venv" check
    echo "$want" >"$stamp"
  fi
  choose_gl "$venv"
}

setup() {  # .venv holds exactly requirements.lock plus this package (editable)
  locked_venv .venv 3 "$LOCK ($(grep -c '==' "$LOCK") pinned packages)" "$LOCK"
}

newest() {  # .venv-newest: the newest versions pyproject allows, torch pinned as above
  local venv=.venv-newest
  need_disk "$venv" 3
  make_venv "$venv"
  say "installing the newest allowed versions into $venv"
  # every dependency at its newest allowed release except torch, kept at the CPU build (an
  # eager upgrade would replace it with the multi-GB CUDA build)
  pip_quiet "$venv" install --upgrade --upgrade-strategy eager -e ".[dev,ray]" $TORCH
  pip_quiet "$venv" check
  "$venv/bin/python" -m pip freeze --exclude-editable | sed 's/+[a-z0-9.]*$//' | sort -f >"$venv/freeze.txt"
  say "versions that differ from $LOCK:"
  grep -v '^#' "$LOCK" | sort -f | diff - "$venv/freeze.txt" | sed -n 's/^> /  newest: /p' >&2 || true
  choose_gl "$venv"
}

vision() {  # .venv-vision: the lock with torch 2.14.1 + torchvision 0.29.1 (see VISION_TORCH)
  local reqs
  reqs="$(mktemp)"
  grep -v '^torch==' "$LOCK" >"$reqs"
  # shellcheck disable=SC2086  # lists of pins
  locked_venv .venv-vision 8 "$LOCK with $VISION_TORCH and motmetrics (5.5 GB, a few minutes)" \
    "$reqs" $VISION_TORCH $VISION_EXTRA
  rm -f "$reqs"
}

lock() {  # resolve pyproject (+ extra pins) in a scratch venv and write requirements.lock
  local venv
  venv="$(mktemp -d)/venv"
  make_venv "$venv"
  say "resolving pyproject.toml${*:+ with $*} in $venv"
  pip_quiet "$venv" install $TORCH
  pip_quiet "$venv" install -e ".[dev,ray]" "$@"
  {
    echo "# The tested dependency set: run.sh installs exactly these (pip install -r)."
    echo "# Made by \`bash run.sh lock${*:+ $*}\` on $(date -u +%F), $("$venv/bin/python" -V), $(uname -m)."
    echo "# pyproject.toml keeps open ranges for library users; \`bash run.sh newest\` tests those."
    # local version labels (+cpu, +cu130) dropped: "==2.14.1" matches the file on disk
    "$venv/bin/python" -m pip freeze --exclude-editable | sed 's/+[a-z0-9.]*$//'
  } >"$LOCK.tmp"
  mv "$LOCK.tmp" "$LOCK"
  rm -rf "$(dirname "$venv")"
  say "wrote $LOCK ($(grep -c '==' "$LOCK") packages)"
}

case "${1:-}" in
  reproduce) shift; setup; exec .venv/bin/canny-twin reproduce "$@" ;;
  test) shift; setup; exec .venv/bin/python -m pytest "$@" ;;
  newest) shift; newest; exec .venv-newest/bin/python -m pytest "$@" ;;
  vision) shift; vision
    [ $# -gt 0 ] || set -- tests/test_people_detector.py
    exec .venv-vision/bin/python -m pytest "$@" ;;
  lock) shift; lock "$@" ;;
  *) echo "usage: bash run.sh reproduce [--full] | test [pytest args] | newest [pytest args] | vision [pytest args] | lock [pip specs]" >&2
     exit 2 ;;
esac
