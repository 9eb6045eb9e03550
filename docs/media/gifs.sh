#!/usr/bin/env bash
# The README's GIFs, docs/media/<task>.gif: per task the best baseline of docs/results.md and,
# for the tasks given a trained run, the learned policy beside it; the comparison's first seed
# (1000), the whole episode in ~4 s at 10 fps; a panel 480 px wide and 360 px tall (--size
# 360x480, HEIGHTxWIDTH), so a GIF is 480x360 px (960x360 px with a learned panel), seen from the
# camera that follows the robot (aecom_gym.envs.render.follow_camera).
#
#   MUJOCO_GL=egl bash docs/media/gifs.sh [TASK=RUN ...]   # e.g. hover-bend=runs/bench/hover-bend_ppo_s0
#
# TASK=RUN pairs name the learned policies; with any given, only those tasks are redrawn
# (TASK= with no run: that task's baseline alone).
set -euo pipefail
cd "$(dirname "$0")/../.."
declare -A BEST=([hover-bend]=smc+tension+imu [circle-trace]=smc+tip-smc
                 [varying-tip-load]=smc+tension+imu [aerial-grasp]=grasp-fsm)
declare -A SPEED=([hover-bend]=2.6 [circle-trace]=2.6 [varying-tip-load]=2.6 [aerial-grasp]=4)
declare -A RUN=()
for arg in "$@"; do RUN[${arg%%=*}]=${arg#*=}; done
tasks=("${!RUN[@]}")
[[ $# -eq 0 ]] && tasks=(hover-bend circle-trace varying-tip-load aerial-grasp)
for task in "${tasks[@]}"; do
  policy=()
  [[ -n "${RUN[$task]:-}" ]] && policy=(--policy "${RUN[$task]}")
  "${PYTHON:-python}" -m aecom_gym.studies.play --env "AeCoM/$task-v0" --baseline "${BEST[$task]}" \
    "${policy[@]}" --video "docs/media/$task.gif" --seed 1000 --fps 10 \
    --speed "${SPEED[$task]}" --size 360x480
done
