"""The simulated Pepper's speed: physics steps, forward kinematics, offscreen frames, the demo video.

1. Physics: ``SimPepper.step`` steps per second (timestep 2 ms) standing still (MuJoCo runs
   the steps in one call), with every joint moving (the set points are ramped in Python
   each step) and with the base driving too.
2. Forward kinematics: single calls and the batch variant, poses per second.
3. Rendering: ``render()`` frames per second at 640x480, offscreen (EGL, Mesa's llvmpipe),
   on one core (a child process pinned to one CPU with ``LP_NUM_THREADS=1``) and on all.
4. The demo: ``render_demo`` (5 s of motion at 30 frames/s, rendered and encoded to MP4),
   wall time (best of 3) and how much faster than real time.

Target: at least 30 frames/s at 640x480 on one core, so narration videos render faster
than real time.

Run: ``.venv/bin/python benchmarks/bench_robot.py``
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _report  # noqa: F401  (puts the repository on sys.path)
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def _best(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def bench_physics(seconds: float = 4.0) -> list[list]:
    from narrob_agent.robot.joints import JOINT_LIMITS, JOINT_NAMES
    from narrob_agent.robot.sim import SimPepper

    low = [JOINT_LIMITS[n][0] for n in JOINT_NAMES]
    high = [JOINT_LIMITS[n][1] for n in JOINT_NAMES]
    rows = []
    with SimPepper() as robot:
        steps = round(seconds / robot.timestep)

        def still():
            robot.reset()
            robot.step(seconds)

        def moving(base: bool):
            def run():
                robot.reset()
                if base:
                    robot.set_base_velocity(0.3, 0.0, 0.5)
                for i in range(8):  # a new far target every half second: always moving
                    robot.set_targets(list(JOINT_NAMES), high if i % 2 == 0 else low)
                    robot.step(seconds / 8)
            return run

        for label, fn in (("standing still", still), ("all 15 joints moving", moving(False)),
                          ("all joints moving, base driving", moving(True))):
            best = _best(fn)
            rows.append([label, f"{steps:,}", f"{best * 1000:.0f} ms", f"{steps / best:,.0f}",
                         f"{seconds / best:,.0f}x"])
    return rows


def bench_kinematics(n: int = 20_000) -> list[list]:
    from narrob_agent.robot.joints import JOINT_NAMES, LOWER, UPPER
    from narrob_agent.robot.kinematics import forward_kinematics, forward_kinematics_batch

    poses = np.random.default_rng(0).uniform(LOWER, UPPER, size=(n, len(JOINT_NAMES)))
    mappings = [dict(zip(JOINT_NAMES, row)) for row in poses[:5000]]
    forward_kinematics(mappings[0])  # load the model
    single = _best(lambda: [forward_kinematics(p) for p in mappings])
    batch = _best(lambda: forward_kinematics_batch(poses))
    return [["forward_kinematics (one pose a call, 11 points)", f"{len(mappings):,}", f"{single * 1000:.0f} ms",
             f"{len(mappings) / single:,.0f}"],
            ["forward_kinematics_batch (N x 15 array)", f"{n:,}", f"{batch * 1000:.0f} ms", f"{n / batch:,.0f}"]]


def measure_rendering(frames: int = 150) -> dict:
    """Frames per second of render() and of the whole demo, in this process."""
    from narrob_agent.robot.demo import render_demo
    from narrob_agent.robot.sim import SimPepper

    out = {}
    with SimPepper() as robot:
        robot.set_pose({"RShoulderPitch": -1.0, "HeadYaw": 0.5})
        for camera in ("front", None):
            robot.render(camera=camera)  # warm up (first frame builds the GL context)

            def run():
                for _ in range(frames):
                    robot.step(1 / 30)
                    robot.render(camera=camera)

            out[f"render {camera or 'free'}"] = frames / _best(run)
    with tempfile.TemporaryDirectory() as tmp:
        result = min((render_demo(Path(tmp) / "demo.mp4") for _ in range(3)), key=lambda r: r.wall)
    out["demo wall"] = result.wall
    out["demo frames"] = result.frames
    out["demo seconds"] = result.seconds
    return out


def _one_core() -> dict:
    """measure_rendering() in a child process on one CPU, llvmpipe with one thread."""
    env = dict(os.environ, LP_NUM_THREADS="1", MUJOCO_GL="egl")
    cpu = min(os.sched_getaffinity(0))
    code = (f"import os, sys, json; os.sched_setaffinity(0, {{{cpu}}}); sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            "import bench_robot; print(json.dumps(bench_robot.measure_rendering()))")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    physics = bench_physics()
    kinematics = bench_kinematics()
    one = _one_core()
    every = measure_rendering()
    cores = os.cpu_count()
    render_rows = []
    for label, key in (("render() front camera, 640x480", "render front"),
                       ("render() free camera, 640x480", "render free")):
        render_rows.append([label, f"{one[key]:.1f}", f"{every[key]:.1f}"])
    for data in (one, every):
        data["demo fps"] = data["demo frames"] / data["demo wall"]
    render_rows.append(["demo: 5 s at 30 frames/s, rendered + encoded to MP4 (frames/s)",
                        f"{one['demo fps']:.1f}", f"{every['demo fps']:.1f}"])
    render_rows.append(["demo: wall time (faster than real time by)",
                        f"{one['demo wall']:.2f} s ({one['demo seconds'] / one['demo wall']:.1f}x)",
                        f"{every['demo wall']:.2f} s ({every['demo seconds'] / every['demo wall']:.1f}x)"])
    load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    body = (f"Load average when it finished (1 / 5 / 15 min): {load}; other work on the machine "
            "lowers these numbers, so each is the best of 3 runs.\n\n"
            "### Physics (`SimPepper.step`, timestep 2 ms)\n\n"
            + _report.table(["run", "steps", "time (best of 3)", "steps/s", "vs real time"], physics)
            + "\n\n### Forward kinematics\n\n"
            + _report.table(["call", "poses", "time (best of 3)", "poses/s"], kinematics)
            + "\n\n### Offscreen rendering (EGL, Mesa llvmpipe; each frame after a 1/30 s step)\n\n"
            + _report.table(["what", "frames/s, one core", f"frames/s, {cores} cores"], render_rows)
            + "\n\nOne core: a child process pinned to one CPU with `LP_NUM_THREADS=1`. Target: at least "
              "30 frames/s at 640x480 on one core. Multisampling is off in `pepper.xml` "
              "(`offsamples=\"0\"`): at 2 samples the same frame renders at about 30 frames/s on one core "
              "instead of about 70; shadows and reflections are off too.")
    print(body)
    _report.write_section("robot", "Robot: simulation steps, forward kinematics, offscreen frames", body)


if __name__ == "__main__":
    main()
