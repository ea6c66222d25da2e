"""taskctl: QP-based task-priority control of robot arms."""

from taskctl.controller import Controller, Step
from taskctl.hqp import HQP
from taskctl.model import RobotModel
from taskctl.solution import LevelReport, Solution, Solver, Status
from taskctl.stack import Level, Stack
from taskctl.task import Limit, Rows, State, Task

__all__ = [
    "HQP",
    "Controller",
    "Level",
    "LevelReport",
    "Limit",
    "RobotModel",
    "Rows",
    "Solution",
    "Solver",
    "Stack",
    "State",
    "Status",
    "Step",
    "Task",
]
