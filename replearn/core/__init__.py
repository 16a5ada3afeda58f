"""The contracts between plants, laws and the trial loop: the Task and the Trial."""
