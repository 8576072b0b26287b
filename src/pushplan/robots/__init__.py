"""The Katana arm's planning: fingertip IK (`ik`, mink) and collision-free approach motions (`motion`, OMPL)."""
