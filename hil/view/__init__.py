"""The live view in a browser: what the operators of the FLEA saw while it ran."""
