"""LDEM studies from the command line: size sweeps over seeds and sizes (study) and their plots
(plots)."""
