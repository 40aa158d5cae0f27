"""What the learners optimise: the paper's Eqn 2, plus what the study's success test counts.

The study scores a controller by strict success (docs/protocol.md): the object is within the 2 cm
arrival radius at every physics step of the last second, and no cable broke. Eqn 2 alone
(the integral of the distance, plus 50 per second lost to a break) barely sees that: a team
that arrives in 3 s and drifts to 2.5 cm over the last seconds costs a few mm·s more than one
that holds, so a GA on Eqn 2 alone traded held targets for a faster approach. Both learners
therefore add the same terms, with the same weights in the same units:

- **outside**: the share of the episode's physics steps the object spends outside the
  arrival radius (a broken episode's lost time counts as outside). It counts reaching the
  radius (every second before arrival is outside) and staying there (every step out after
  arrival too), graded, so it rewards the first arrival and punishes a late drift alike.
- **failure** (GA only): 1 for an episode that is not a strict success. Success is only known
  at the end of an episode and time is not an input of the Q-tables, so Q-learning cannot
  credit it to a state; it sees the outside term step by step instead.
- **effort** (GA only): the mean |dV| per control period (V), so a rule base cannot buy its
  success by chattering. Q-learning's effort control is its slew limit (at most one voltage
  level per period), and its tables do not see the previous voltage a |dV| term would need.

GA, per episode: ``J = C_Eqn2 + w_out * outside + w_fail * (1 - success) + w_dv * mean|dV|``,
the fitness being the mean of J over the training scenarios. Q-learning, per control period t:
``r_t = R_t (Eqn 3) - w_out * outside_t / K``, ``outside_t`` the share of the period's physics
steps outside the radius and K the periods per episode, so an episode's undiscounted return is
Eqn 3's (start distance minus end distance) minus ``w_out * outside``. All weights 0 give the
paper's objective and reward.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cable_mj.physics.params import CableParams

if TYPE_CHECKING:  # the registry imports every module of cable_mj.methods: this one stays light
    from cable_mj.envs.batch import Episodes


def outside_share(episodes: Episodes, params: CableParams) -> np.ndarray:
    """(B,) share of each episode's physics steps outside the arrival radius (time after a
    break counts as outside). Needs the episodes' tracking metrics counted from t = 0."""
    inside = np.nan_to_num(episodes.inside_fraction) * episodes.t_end / params.episode_s
    return 1.0 - inside


def episode_objective(
    episodes: Episodes, params: CableParams, outside_weight: float, failure_weight: float, effort_weight: float
) -> np.ndarray:
    """(B,) the GA's objective J of each episode (lower is better); see the module docstring."""
    effort = np.nan_to_num(episodes.mean_abs_dv)
    return (
        episodes.cost
        + outside_weight * outside_share(episodes, params)
        + failure_weight * (~episodes.success)
        + effort_weight * effort
    )


def step_reward(progress, inside, outside_weight, periods):
    """Q-learning's reward of one control period (numbers or arrays alike; the training loop
    compiles it): Eqn 3's ``progress`` minus the outside term's share of the period (``inside``:
    the share of its physics steps within the radius; ``periods``: the control periods per episode)."""
    return progress - outside_weight * (1.0 - inside) / periods
