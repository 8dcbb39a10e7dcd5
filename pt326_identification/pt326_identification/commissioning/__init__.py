"""Commissioning a bench in one command (issue 20): experiment, identification, twin."""
