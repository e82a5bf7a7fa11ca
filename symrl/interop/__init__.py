"""Bridges to the trainers researchers already use: `symrl.interop.brax` trains a symrl task with
brax's own PPO (`brax.training.agents.ppo`) on the installed jax."""
