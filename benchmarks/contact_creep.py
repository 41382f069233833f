"""MuJoCo's soft friction: how fast does a loaded foot-sized sphere creep under a sideways push?

A 22 mm sphere (slide joints in x and z, no rotation: any x motion is sliding) rests on a plane with
friction 1 under the env's solver (elliptic cone, 5 ms step); after 1 s a constant sideways force below
mu m g is applied, and the mean x speed of its last 0.25 s is the creep. Swept over impratio and over
the contact damping ratio the restitution randomization sets (trainers/env/randomization.py).
Run: `python benchmarks/contact_creep.py`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from trainers.env.randomization import restitution_to_dampratio

TIMESTEP = 0.005


def creep(mass: float, push: float, impratio: float = 1.0, dampratio: float = 1.0) -> float:
    """Steady sliding speed [m/s] of the sphere under ``push`` N sideways."""
    xml = f"""<mujoco><option timestep="{TIMESTEP}" cone="elliptic" impratio="{impratio}"/><worldbody>
      <geom type="plane" size="0 0 1" friction="1 0.005 0.0001"/>
      <body pos="0 0 0.022"><joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
      <geom type="sphere" size="0.022" mass="{mass}" priority="1" friction="1 0.02 0.01" solref="0.02 {dampratio}"/>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    speeds = []
    for i in range(400):
        if i > 200:
            d.xfrc_applied[1, 0] = push
        mujoco.mj_step(m, d)
        speeds.append(d.qvel[0])
    return float(np.mean(speeds[-50:]))


def main() -> None:
    print("3.8 kg (a quarter GO2), push 5 / 10 / 20 / 30 N [mm/s]:")
    for impratio in (1.0, 2.0, 5.0, 10.0):
        print(f"  impratio {impratio:g}: " + ", ".join(f"{1e3 * creep(3.8, f, impratio):.1f}" for f in (5, 10, 20, 30)))
    print("10 kg, push 20 N, by restitution e (damping ratio) [mm/s]:")
    for e in (0.0, 0.2, 0.4):
        z = float(restitution_to_dampratio(np.array([e]), TIMESTEP)[0])
        print(f"  e {e:g} (damping ratio {z:.2f}): {1e3 * creep(10.0, 20.0, dampratio=z):.1f}")


if __name__ == "__main__":
    main()
