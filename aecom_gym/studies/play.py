"""Watch a learned policy or a baseline fly an AeCoM env: a video file, or MuJoCo's viewer.

    python -m aecom_gym.studies.play --env AeCoM/hover-bend-v0 --baseline smc+tension --video hb.mp4
    python -m aecom_gym.studies.play --env AeCoM/hover-bend-v0 --policy runs/hover-bend_ppo_s0
    python -m aecom_gym.studies.play --env AeCoM/hover-bend-v0 --policy runs/hover-bend_ppo_s0 \\
        --baseline smc+tension+imu --video docs/media/hover-bend.gif --fps 10 --speed 2.5

``--policy`` takes a ``train.py`` run folder (or an SB3 ``.zip``), ``--baseline`` a name of
``aecom_gym.baselines.BASELINES``; with both, the two fly the same seeds side by side, each panel
labelled. ``--video`` writes ``.mp4`` (H.264 through imageio-ffmpeg, the ``video`` extra) or
``.gif`` (Pillow), rendered offscreen (headless: ``MUJOCO_GL=egl``, set by ``import
aecom_gym`` when there is no display). Without ``--video`` the passive viewer opens, which needs
a display. The policies act deterministically, as in the benchmark.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

import aecom_gym


def render_env(env_id: str, size=(240, 320), **kwargs):
    """``gym.make(env_id, render_mode="rgb_array")`` with cheaper offscreen frames: no
    multisampling and a 1024 px shadow map (the model's 4x MSAA and 4096 px map cost ~0.6 s a
    240x320 frame on a CPU's software GL (llvmpipe) under load, these ~0.19 s; physics
    untouched)."""
    import gymnasium as gym

    env = gym.make(env_id, render_mode="rgb_array", render_size=size, **kwargs)
    quality = env.unwrapped.model.vis.quality
    quality.offsamples, quality.shadowsize = 0, 1024
    return env


def record(env, policy, seed: int = 0, fps: int = 25, speed: float = 1.0,
           seconds: float | None = None) -> list[np.ndarray]:
    """Frames of one episode of ``policy`` on ``env`` (``render_mode="rgb_array"``).

    Args:
        env: the env, made with ``render_mode="rgb_array"``.
        policy: ``reset()`` and ``predict(obs, deterministic=True) -> (action, state)``.
        seed: the episode's ``reset`` seed.
        fps: frame rate the frames are meant to play at.
        speed: playback speed over real time (2: a 10 s episode plays in 5 s).
        seconds: stop after this much robot time (default: the whole episode).

    Returns:
        (H, W, 3) uint8 frames: the reset state, then every ``control rate * speed / fps``-th
        step.
    """
    stride = max(1, round(env.metadata["render_fps"] * speed / fps))
    dt = 1.0 / env.metadata["render_fps"]
    obs, _ = env.reset(seed=int(seed))
    policy.reset()
    frames, step, done = [env.render()], 0, False
    while not done and (seconds is None or step * dt < seconds):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
        step += 1
        if step % stride == 0 or done:
            frames.append(env.render())
    return frames


def label(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` on a dark strip at its top left."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    box = draw.textbbox((4, 3), text)
    draw.rectangle((0, 0, box[2] + 4, box[3] + 3), fill=(20, 20, 20))
    draw.text((4, 3), text, fill=(255, 255, 255))
    return np.asarray(img)


def side_by_side(panels: list[list[np.ndarray]]) -> list[np.ndarray]:
    """Frame lists joined left to right; a shorter one holds its last frame."""
    n = max(len(p) for p in panels)
    return [np.concatenate([p[min(i, len(p) - 1)] for p in panels], axis=1) for i in range(n)]


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """``.mp4`` (H.264, imageio-ffmpeg) or ``.gif`` (Pillow, one shared palette, looping).

    Raises:
        ValueError: another suffix, or no frames.
        ImportError: imageio / imageio-ffmpeg missing (``pip install "aecom_gym[video]"``).
    """
    path = Path(path)
    if not frames:
        raise ValueError(f"no frames to write to {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        from PIL import Image

        # one palette for all frames, from 5 of them: the fast octree keeps the small saturated
        # targets and robot parts (median cut spends its colours on the floor's shades) and
        # gives smaller files
        sample = np.concatenate([frames[i] for i in np.linspace(0, len(frames) - 1, 5).round()
                                 .astype(int)], axis=0)
        palette = Image.fromarray(sample).quantize(colors=128,
                                                   method=Image.Quantize.FASTOCTREE)
        images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
                  for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                       duration=round(1000 / fps), optimize=True)
        return
    if path.suffix != ".mp4":
        raise ValueError(f"--video {path}: expected a .mp4 or .gif file")
    try:
        import imageio.v2 as imageio
    except ImportError as err:
        raise ImportError('writing mp4 needs imageio and imageio-ffmpeg: pip install '
                          '"aecom_gym[video]"') from err
    with imageio.get_writer(path, fps=fps, codec="libx264", quality=7,
                            macro_block_size=8) as writer:
        for f in frames:
            writer.append_data(f)


def make_policies(env_id: str, policy: str | None, baseline: str | None, size) -> list:
    """``[(label, env, policy)]``: one rgb_array env per policy, made with the learned
    policy's own env kwargs where it has them."""
    out = []
    if baseline is not None:
        from aecom_gym.baselines import make_baseline

        env = render_env(env_id, size)
        out.append((f"baseline: {baseline}", env, make_baseline(env, baseline)))
    if policy is not None:
        from aecom_gym.deployment.policy import LearnedPolicy

        learned = LearnedPolicy(policy)
        if learned.env_id not in (None, env_id):
            raise ValueError(f"--policy {policy} was trained on {learned.env_id}, not {env_id}")
        env = render_env(env_id, size, **learned.config.get("env_kwargs", {}))
        out.append((f"learned: {learned.name}", env, learned))
    return out


def play_video(args) -> int:
    players = make_policies(args.env, args.policy, args.baseline, args.size)
    frames = []
    try:
        for episode in range(args.episodes):
            panels = [[label(f, name) for f in record(env, pol, args.seed + episode, args.fps,
                                                      args.speed, args.seconds)]
                      for name, env, pol in players]
            frames += side_by_side(panels)
    finally:
        for _, env, _ in players:
            env.close()
    write_video(args.video, frames, args.fps)
    print(f"wrote {args.video}: {len(frames)} frames at {args.fps} fps, "
          f"{args.video.stat().st_size / 1e3:.0f} kB")
    return 0


def play_viewer(args) -> int:
    """Real-time playback in MuJoCo's passive viewer."""
    import gymnasium as gym

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("aecom_gym.studies.play: error: no display for the viewer (DISPLAY is not set); pass "
              "--video out.mp4 to render offscreen", file=sys.stderr)
        return 2
    (name, rgb_env, policy), = make_policies(args.env, args.policy, args.baseline, args.size)
    rgb_env.close()
    kwargs = getattr(policy, "config", {}).get("env_kwargs", {})
    env = gym.make(args.env, render_mode="human", **kwargs)
    dt = 1.0 / env.metadata["render_fps"] / args.speed
    try:
        for episode in range(args.episodes):
            obs, _ = env.reset(seed=args.seed + episode)
            policy.reset()
            done = False
            while not done:
                t = time.perf_counter()
                obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
                done = terminated or truncated
                time.sleep(max(0.0, dt - (time.perf_counter() - t)))
    finally:
        env.close()
    return 0


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help=f"env ID, one of {list(aecom_gym.ENV_IDS)}")
    p.add_argument("--policy", metavar="RUN", help="a train.py run folder or an SB3 .zip")
    p.add_argument("--baseline", metavar="NAME", help="a baseline name, e.g. smc+tension")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0, help="reset seed of the first episode")
    p.add_argument("--video", type=Path, metavar="OUT", help="write OUT (.mp4 or .gif)")
    p.add_argument("--fps", type=int, default=25, help="frame rate of the video")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed over real time")
    p.add_argument("--seconds", type=float, help="robot time per episode (default: all of it)")
    p.add_argument("--size", default="240x320", help="frame HEIGHTxWIDTH of a panel")
    args = p.parse_args(argv)
    if args.env not in aecom_gym.ENV_IDS:
        p.error(f"unknown env {args.env!r}; allowed: {', '.join(aecom_gym.ENV_IDS)}")
    if args.policy is None and args.baseline is None:
        p.error("give --policy RUN or --baseline NAME (both: side by side)")
    if args.video is None and args.policy and args.baseline:
        p.error("the viewer shows one policy: pass --video to see both side by side")
    if args.video is not None and args.video.suffix not in (".mp4", ".gif"):
        p.error(f"--video {args.video}: expected a .mp4 or .gif file")
    for name in ("episodes", "fps", "speed", "seconds"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            p.error(f"--{name} must be positive, got {value}")
    size = args.size.lower().split("x")
    if len(size) != 2 or not all(v.isdigit() and int(v) > 0 for v in size):
        p.error(f"--size {args.size!r}: expected HEIGHTxWIDTH, e.g. 240x320")
    args.size = (int(size[0]), int(size[1]))
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        return play_video(args) if args.video is not None else play_viewer(args)
    except (ValueError, FileNotFoundError) as err:  # unknown baseline, missing run folder
        print(f"aecom_gym.studies.play: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
