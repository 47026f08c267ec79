"""The pictures of docs/environment.md's walls section: a room door in a wall, a sliding door against a
wall, a room door at the end of a hallway, each with the classical policy (c2, the map given) part
way through its opening.

Usage: ``MUJOCO_GL=egl python -m scripts.wall_images [--out docs/img]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

#: (file, id, seed, policy steps before the picture, camera distance [m], azimuth offset [deg], elevation [deg])
IMAGES = (("walls_room_door.png", "door_gym/RoomDoorWall-v1", 1, 45, 4.2, -50.0, -22.0),
          ("walls_sliding_door.png", "door_gym/SlidingDoorWall-v1", 2, 90, 4.2, -40.0, -22.0),
          ("walls_hallway.png", "door_gym/RoomDoorHallway-v1", 8, 90, 4.0, -10.0, -60.0))


def render(env_id: str, seed: int, steps: int, distance: float, azimuth: float, elevation: float,
           size: tuple[int, int] = (480, 360)) -> np.ndarray:
    import gymnasium as gym

    import door_gym  # noqa: F401
    from policies import ClassicalPolicy

    from door_gym_lab.episode import play_episode

    env = gym.make(env_id, render_mode="rgb_array", width=size[0], height=size[1])
    play_episode(env, ClassicalPolicy.for_env(env, controller="c2"), seed, max_steps=steps, reset_attempts=1)
    import mujoco

    u = env.unwrapped
    cam = u._camera()  # the env's view (base and handle in the middle), wider, to show the walls
    cam.distance, cam.elevation = distance, elevation
    base, handle = u.data.xpos[u._idx.robot.base_body], u.data.site_xpos[u._idx.handle_site]
    cam.azimuth = float(np.degrees(np.arctan2(*(handle - base)[1::-1]))) + azimuth
    renderer = mujoco.Renderer(u.model, size[1], size[0])
    renderer.update_scene(u.data, camera=cam)
    frame = renderer.render()
    renderer.close()
    env.close()
    return frame


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/img")
    args = parser.parse_args(argv)
    import imageio.v2 as imageio

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, env_id, seed, steps, *camera in IMAGES:
        imageio.imwrite(out / name, render(env_id, seed, steps, *camera), optimize=True)
        print(f"{out / name}: {env_id} seed {seed}, {(out / name).stat().st_size / 1024:.0f} KB")
    return 0
