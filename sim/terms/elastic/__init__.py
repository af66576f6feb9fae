"""Tet terms: the elastic energies of a tet (stable neo-Hookean, fibres), summed into the body's
tet law."""
