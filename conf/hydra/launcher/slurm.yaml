# Slurm cluster sweeps: `pip install -e ".[cluster]"`, then add `hydra/launcher=slurm` to a -m run,
# e.g. `srtd-collect -m scale=paper 'tasks=[reach-v3],[push-v3]' hydra/launcher=slurm`.
# Every job is one Hydra run; resumability makes requeued jobs continue where they stopped.
defaults:
  - submitit_slurm
timeout_min: 720            # a paper-scale SAC task takes about 3 h here; leave room
cpus_per_task: 2
mem_gb: 16
nodes: 1
tasks_per_node: 1
partition: null             # set for your cluster
max_num_timeout: 3          # requeue on timeout; the job resumes from its checkpoint
array_parallelism: 64
