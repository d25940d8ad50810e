"""The M7 recursion written out literally, no memo, no pruning: the yardstick for the planners."""

import math

from restaurant_marl import BeliefModel


def q_value(model: BeliefModel, belief, action, h, gamma):
    step = model.step(belief, action)
    if step.ticks > h:
        return None
    now = sum(gamma ** k * r for k, r in enumerate(step.tick_rewards))
    later = sum(p * value(model, b, h - step.ticks, gamma) for p, _, b in step.outcomes)
    return now + gamma ** step.ticks * later


def value(model: BeliefModel, belief, h, gamma):
    if h == 0:
        return 0.0
    best = -math.inf
    for a in model.legal_actions(belief):
        q = q_value(model, belief, a, h, gamma)
        if q is not None:
            best = max(best, q)
    return best
