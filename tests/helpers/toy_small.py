"""The one small toy-reach trainer configuration that tests share: 16 envs x 16 steps an iteration, 2
minibatches, 1 epoch (every env ends one 50-step episode within 4 iterations). Tests that train
toy-reach with it, at the same seed count, build identical XLA programs (the trainer's step does not
depend on `iterations`), which the test session's compilation cache then compiles once."""

SMALL = {"num_envs": 16, "unroll_length": 16, "num_minibatches": 2, "num_epochs": 1}
