"""Obstacle-avoidance brain of a drone's companion computer."""
