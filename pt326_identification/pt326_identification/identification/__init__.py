"""Identification: the experiment (the input staircase, its node, ``step_test``), recordings
read as sampled data, the process models and their fit, and the ``identify`` command."""
