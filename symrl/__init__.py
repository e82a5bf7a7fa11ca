"""symrl: morphological-symmetry-aware deep RL (JAX trainer, MJX tasks, Rust verifier)."""

__version__ = "0.1.0"
