"""taskctl: QP-based task-priority control of robot arms."""

from taskctl.controller import Controller, Step
from taskctl.hqp import HQP
from taskctl.model import RobotModel
from taskctl.solution import LevelReport, Solution, Solver, Status
from taskctl.stack import Level, Stack
from taskctl.task import (
    Constraint,
    Limit,
    Objective,
    PoseTask,
    Rows,
    RowWeights,
    State,
    Task,
    TaskError,
    check_rows,
)

__all__ = [
    "HQP",
    "Constraint",
    "Controller",
    "Level",
    "LevelReport",
    "Limit",
    "Objective",
    "PoseTask",
    "RobotModel",
    "RowWeights",
    "Rows",
    "Solution",
    "Solver",
    "Stack",
    "State",
    "Status",
    "Step",
    "Task",
    "TaskError",
    "check_rows",
]
