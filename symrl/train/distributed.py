"""Several processes (one per host, or per GPU) training one run: `jax.distributed` set up from
the command line or the cluster's environment, before anything touches a device.

Every process runs the same command; `jax.devices()` then lists every process's devices, the mesh
of `symrl.train.sharding` spans them and the trainer is the single-process one. Process 0 writes
the run folder (`symrl.train.sharding.is_writer`); the others train their share of the envs and
write nothing. On CPU the cross-process all-reduces use gloo (jax's default
``jax_cpu_collectives_implementation``), on GPU NCCL.

Building the parser imports no jax (`add_arguments`); `initialize` does.
"""

from __future__ import annotations

import os

# JAX's own variables, read by jax.distributed.initialize and its cluster detection (SLURM, Open MPI)
_CLUSTER_VARIABLES = ("JAX_COORDINATOR_ADDRESS", "SLURM_JOB_ID", "OMPI_MCA_orte_hnp_uri", "PMIX_SERVER_URI2")


class DistributedError(Exception):
    """The processes could not be set up (one line)."""


def add_arguments(parser) -> None:
    """The multi-process options of `symrl train` and `symrl compare`."""
    g = parser.add_argument_group(
        "several processes", "one run over the devices of several processes (hosts): start the same command in "
        "each, with --process-id 0..N-1; process 0 writes the run folder (a folder every process can read, "
        "for --resume). Under SLURM or Open MPI, --distributed alone takes all three from the job's environment")
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help="address of process 0, where it listens for the others (default: $JAX_COORDINATOR_ADDRESS, "
                        "or the cluster's)")
    g.add_argument("--num-processes", type=int, metavar="N", help="number of processes of the run")
    g.add_argument("--process-id", type=int, metavar="I", help="this process's index, 0..N-1")
    g.add_argument("--distributed", action="store_true",
                   help="join a multi-process run even without the three options above (their values from the "
                        "environment: SLURM, Open MPI, $JAX_COORDINATOR_ADDRESS)")


def wanted(args) -> bool:
    """Whether the command line asks for a multi-process run."""
    return bool(args.distributed or args.coordinator or args.num_processes is not None
                or args.process_id is not None)


def initialize(args) -> None:
    """`jax.distributed.initialize` from the options (those not given: from the environment), when
    `wanted`; a no-op otherwise. Must run before anything touches a device.

    Raises:
        DistributedError: a bad or missing value, or the processes did not all connect (one line).
    """
    if not wanted(args):
        return
    if args.num_processes is not None and args.num_processes < 1:
        raise DistributedError(f"--num-processes must be at least 1, got {args.num_processes}")
    if args.process_id is not None and args.num_processes is not None \
            and not 0 <= args.process_id < args.num_processes:
        raise DistributedError(f"--process-id must be in [0, {args.num_processes - 1}], got {args.process_id}")
    if args.coordinator is not None and not _is_address(args.coordinator):
        raise DistributedError(f"--coordinator must be HOST:PORT, got {args.coordinator!r}")
    import jax
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():  # a bug of ours: something touched a device first
        raise DistributedError("the JAX backend was initialised before jax.distributed.initialize")
    missing = [flag for flag, v in (("--coordinator", args.coordinator), ("--num-processes", args.num_processes),
                                    ("--process-id", args.process_id)) if v is None]
    try:
        jax.distributed.initialize(coordinator_address=args.coordinator, num_processes=args.num_processes,
                                   process_id=args.process_id)
    except (ValueError, TypeError) as e:  # a value neither given nor found in the environment
        found = [v for v in _CLUSTER_VARIABLES if v in os.environ]
        where = f"the environment ({', '.join(found)})" if found else "no cluster environment (SLURM, Open MPI)"
        raise DistributedError(f"{' '.join(str(e).split())} (not given: {', '.join(missing) or 'none'}; "
                               f"{where})") from None
    except RuntimeError as e:  # e.g. the others did not connect within the initialization timeout
        text = " ".join(str(e).split())
        raise DistributedError(f"the processes did not connect: {text[:300]}") from None


def exit_now(status: int) -> None:
    """End the process at once, after its one line. Once another process has died, jax's exit
    handler would wait in the distributed runtime's shutdown barrier for the dead one (minutes), and
    the runtime's own error reports would follow the line; the run folder's files are whole already."""
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def _is_address(text: str) -> bool:
    host, sep, port = text.rpartition(":")
    return bool(sep and host and port.isdigit())


def describe() -> str | None:
    """``"process I of N"`` in a multi-process run, else None."""
    import jax

    return f"process {jax.process_index()} of {jax.process_count()}" if jax.process_count() > 1 else None
