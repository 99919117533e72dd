"""Workspace-wide pytest set-up: the srl_common test harness (isolated ROS domain per run,
in-process nodes, node processes) is a plugin for every test in test/ and src/*/test/."""

pytest_plugins = ['srl_common.testing']
