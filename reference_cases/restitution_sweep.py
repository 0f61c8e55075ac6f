"""Write the restitution sweep: a ball hitting a floor with a clamped linear spring-dashpot
(fn >= 0, as in YADE's ViscEl law and LIGGGHTS' limitForce), the dashpot chosen from
the target restitution e by inverting the exact solution of Schwager & Poeschel (2007).

Run from this folder: python restitution_sweep.py (rewrites restitution_e*.toml).
"""

import math
from pathlib import Path

MASS, RADIUS, STIFFNESS, SPEED = 0.02, 0.01, 1e6, 1.0  # kg, m, N/m, m/s
TARGETS = (0.2, 0.4, 0.6, 0.8, 1.0)


def clamped_impact(c):
    """(restitution, geometric contact duration in s) of the clamped spring-dashpot with
    damping c (N s/m) on a ball of MASS against a wall (m* = MASS)."""
    w0 = math.sqrt(STIFFNESS / MASS)
    g = c / (2.0 * MASS)
    w = math.sqrt(w0 * w0 - g * g)
    t_s = (math.pi - math.atan2(2.0 * g * w, w0 * w0 - 2.0 * g * g)) / w  # the force vanishes
    e = -math.exp(-g * t_s) * (math.cos(w * t_s) - g / w * math.sin(w * t_s))
    return e, t_s + c / STIFFNESS  # still overlapping by c v_s / k, it leaves c / k later


def damping_for(e):
    """The dashpot c (N s/m) that gives restitution e (bisection; e falls as c grows)."""
    low, high = 0.0, 2.0 * math.sqrt(STIFFNESS * MASS) * (1.0 - 1e-12)
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if clamped_impact(mid)[0] > e else (low, mid)
    return 0.5 * (low + high)


def case_text(e):
    c = 0.0 if e == 1.0 else damping_for(e)
    restitution, duration = clamped_impact(c)
    name = f"restitution_e{round(100 * e):03d}"
    return name, f'''# Restitution sweep (written by restitution_sweep.py): a ball hits a floor at {SPEED} m/s;
# the clamped spring-dashpot's c = {c!r} N s/m is chosen from the target e = {e}
# by inverting Schwager & Poeschel's exact solution (see restitution_sweep.py).

[case]
name = "{name}"
description = "Restitution sweep: a ball on a floor, clamped dashpot chosen for e = {e}"

[[balls.list]]
id = 1
position = [0.0, 0.0, 0.01001]
velocity = [0.0, 0.0, {-SPEED!r}]
radius = {RADIUS!r}
mass = {MASS!r}

[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]

[contact.ball_ball]
normal_stiffness = {STIFFNESS!r}
[contact.ball_wall]
normal_stiffness = {STIFFNESS!r}
normal_damping = {c!r}

[control]
dt = 1e-7
end_time = 6e-4

[output]
trace_balls = [1]
trace_every = 1
energy_every = 10

[[references]]
quantity = "restitution"
pair = [1, "floor"]
value = {e!r}
relative_tolerance = 1e-3
source = "target restitution; c from Schwager & Poeschel 2007 (clamped dashpot)"
[[references]]
quantity = "contact_duration"
pair = [1, "floor"]
value = {duration!r}
relative_tolerance = 1e-3
source = "analytical (clamped dashpot): t_s + c/k"

# YADE and LIGGGHTS follow the native leapfrog recurrence; their ledgers sum the dashpot
# work to first order in dt (see head_on_clamped_c43.toml), an error that grows with c
# (measured at e = 0.2: 1.02e-3 of the kinetic energy).
[tolerances]
trace = 1e-14
peer_energy_balance_relative = 2e-3
'''


if __name__ == "__main__":
    for target in TARGETS:
        name, text = case_text(target)
        (Path(__file__).parent / f"{name}.toml").write_text(text)
        print(name)
