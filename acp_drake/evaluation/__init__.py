"""Evaluating trained policies on the tasks' test scenarios (`python -m acp_drake.evaluate`)."""
