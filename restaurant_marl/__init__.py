"""restaurant-marl: the waiting-tables planning problem as a simulator, exact beliefs and envs.

One robot waiter serves N tables; each table is a small POMDP whose customers'
satisfaction is hidden and keeps evolving while the robot is elsewhere. The
rules are ``docs/spec.md`` (M1-M15, B1-B3, E1-E2).
"""

from .actions import NOOP, IllegalActionError, action_mask, action_name, decode_action, encode_action
from .belief import BeliefModel, BeliefState, BeliefStep, TableBelief, TableOutcome
from .codes import Kind, Request, Tick
from .config import RestaurantConfig
from .coordinator import Coordinator, CoordinatorState, StepResult
from .table import OBS_FIELDS, STATE_FIELDS, TableModel
from .aec_env import env, raw_env
from .parallel_env import parallel_env
from .gym_env import RobotEnv
from .vector import WaitingTablesVectorEnv
from .registration import ENV_ID, register_envs
from .render import save_gif

__version__ = "0.1.0"

register_envs()

__all__ = [
    "RestaurantConfig", "Coordinator", "CoordinatorState", "StepResult", "BeliefModel", "BeliefState", "BeliefStep",
    "TableBelief", "TableOutcome", "TableModel", "Tick", "Kind", "Request", "NOOP", "IllegalActionError",
    "encode_action", "decode_action", "action_name", "action_mask", "STATE_FIELDS", "OBS_FIELDS",
    "env", "raw_env", "parallel_env", "RobotEnv", "WaitingTablesVectorEnv", "ENV_ID", "save_gif",
]
