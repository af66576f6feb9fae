"""The `fissure` command: argument parsing and dispatch (main), and one module per command
family (run and render, scene listing and checks, ldem, preview)."""
