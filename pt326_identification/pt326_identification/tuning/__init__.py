"""Tuning: controller parameters from identified models, checked in closed loop, written as a
params file; the ``tune`` command."""
