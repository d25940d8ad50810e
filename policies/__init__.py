"""Policies and planners for restaurant-marl (baselines, exhaustive, MTP): later issues.

This package imports :mod:`restaurant_marl`, never the reverse.
"""
