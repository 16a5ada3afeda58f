"""What the robot should do: desired motions, their files and timing, the desired force."""
