"""Running trials: the run description, one trial, trial after trial, the History, the check."""
