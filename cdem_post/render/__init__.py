"""Rendering with matplotlib: functions take an Axes and return the artists they drew."""
