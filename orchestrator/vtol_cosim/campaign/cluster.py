"""Campaign workers on a lab's batch system: the job script of a Dask worker for SLURM or PBS.

A campaign runs on any `distributed` cluster whose workers have vtol-cosim installed (the same
version, `pip install vtol-cosim`); nothing else is shared: the archive's bytes go to every worker
with the campaign (runner.DaskCluster), so no shared file system is needed. On a batch system the
workers are jobs: each runs one Dask worker process of `cores` threads, and each thread flies in
a flight process of its own (host.py), so a job flies `cores` flights at once. The scripts are
made by dask-jobqueue's job classes (the optional extra `vtol-cosim[cluster]`), never submitted
here:

    python -m vtol_cosim.campaign.cluster slurm --scheduler tcp://login1:8786 --cores 16 \\
        --memory 32GB --walltime 04:00:00 --queue compute > worker.sh
    sbatch worker.sh            # as many times as jobs are wanted; docs/campaign.md has the recipe
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from vtol_cosim.campaign.runner import check_scheduler_address
from vtol_cosim.errors import ConfigurationError

# dask-jobqueue's cluster class (whose job class writes the script) and the job's id variable,
# which makes each job's worker name unique (a scheduler refuses a second worker of a name)
JOB_CLASSES = {"slurm": ("SLURMCluster", "SLURM_JOB_ID"), "pbs": ("PBSCluster", "PBS_JOBID")}
DEATH_TIMEOUT = 60  # s a worker waits for an unreachable scheduler before its job ends
# What a campaign's worker is started with (the job scripts export it; docs/campaign.md's recipes
# give it): Dask's sampling profiler off. Every 10 ms it walks the stack of every thread of the
# worker, and a campaign worker's threads only wait on their flight processes' pipes (the flights
# run there): measured on a 2-CPU machine, an otherwise idle worker took 0.35-0.40 CPU s per 8 s
# with it, 0.19-0.20 without.
WORKER_ENVIRONMENT = {"DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False"}


def worker_job_script(
    system: str,
    scheduler: str,
    *,
    cores: int,
    memory: str,
    walltime: str,
    queue: str | None = None,
    account: str | None = None,
    python: str | None = None,
    worker_args: Sequence[str] = (),
) -> str:
    """The batch script of one job running a campaign worker that connects to `scheduler`.

    `system`: "slurm" or "pbs"; `memory` as the batch system takes it ("32GB"); `python`: the
    interpreter of the environment vtol-cosim is installed in on the nodes (default: this one);
    `worker_args`: more options of `dask worker` (e.g. `--host` or `--interface`).
    """
    if system not in JOB_CLASSES:
        raise ConfigurationError(f"unknown batch system {system!r} (known: {', '.join(JOB_CLASSES)})")
    if cores < 1:
        raise ConfigurationError(f"--cores {cores}: must be at least 1")
    check_scheduler_address(scheduler)
    try:
        import dask_jobqueue
    except ImportError:
        raise ConfigurationError(
            "job scripts need dask-jobqueue: pip install 'vtol-cosim[cluster]'", element=system
        ) from None
    cluster_class, job_id = JOB_CLASSES[system]
    job = getattr(dask_jobqueue, cluster_class).job_cls(
        scheduler=scheduler,
        name=f"vtol-campaign-${{{job_id}}}",
        cores=cores,
        processes=1,
        memory=memory,
        walltime=walltime,
        queue=queue,
        account=account,
        python=python or sys.executable,
        death_timeout=DEATH_TIMEOUT,
        worker_extra_args=list(worker_args),
        job_script_prologue=[f"export {name}={value}" for name, value in WORKER_ENVIRONMENT.items()],
        job_name="vtol-campaign",
    )
    return job.job_script()


def main(argv: list[str] | None = None) -> int:
    """`python -m vtol_cosim.campaign.cluster SYSTEM --scheduler ...`: print the job script."""
    parser = argparse.ArgumentParser(
        prog="python -m vtol_cosim.campaign.cluster", description=__doc__.splitlines()[0]
    )
    parser.add_argument("system", choices=sorted(JOB_CLASSES))
    parser.add_argument("--scheduler", required=True, metavar="tcp://HOST:PORT")
    parser.add_argument("--cores", type=int, default=1, help="flights at once per job (default 1)")
    parser.add_argument("--memory", default="4GB", help="memory per job (default 4GB)")
    parser.add_argument("--walltime", default="01:00:00", help="HH:MM:SS (default 01:00:00)")
    parser.add_argument("--queue", help="partition (SLURM) or queue (PBS)")
    parser.add_argument("--account")
    parser.add_argument("--python", help="the nodes' interpreter with vtol-cosim (default: this one)")
    args = parser.parse_args(argv)
    try:
        script = worker_job_script(
            args.system,
            args.scheduler,
            cores=args.cores,
            memory=args.memory,
            walltime=args.walltime,
            queue=args.queue,
            account=args.account,
            python=args.python,
        )
    except ConfigurationError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    sys.stdout.write(script)
    return 0


if __name__ == "__main__":
    sys.exit(main())
