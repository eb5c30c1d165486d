"""Tether models. `modal` is the paper's model."""
