"""The robot: conversion of the upstream description and the `RobotModel` of its facts."""

from alma.robot.model import RobotModel, add_robot, load_robot_model

__all__ = ["RobotModel", "add_robot", "load_robot_model"]
