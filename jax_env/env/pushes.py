"""The push test's definitions, shared by the env (jax_env.env.kick), the MuJoCo C replays (jax_env.env.replay) and,
through docs/contracts.md ("Episode", pushes), the Rust loop (kick_sim::Push): a horizontal force on the
trunk's centre of mass acts on the control steps whose start kick time lies in [start, start + WINDOW_S).
Plain arithmetic, so it serves numpy and jax arrays alike and the MuJoCo C tools need not import jax."""

from __future__ import annotations

# Push window [s] (1/3 s = 10 policy steps; the thesis push test).
WINDOW_S = 1.0 / 3.0
# "window": the force on every physics substep of the window; "thesis": on the first substep of each
# control step only (what the thesis code did, 1/8 of the impulse at 240/30 Hz).
MODES = ("window", "thesis")
# Slack on the window's ends [s], so that a control instant computed in float32 falls on the side its
# exact value does.
_EPS = 1e-5


def acts(t0, start):
    """Whether a push that starts at kick time `start` acts on the control step starting at kick time `t0`."""
    return (t0 >= start - _EPS) & (t0 < start + WINDOW_S - _EPS)
