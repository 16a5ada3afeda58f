"""The trial model (the lifted system along a trial) and identification of the robot from trials."""
