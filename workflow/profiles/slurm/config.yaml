# Snakemake profile for a Slurm cluster (snakemake-executor-plugin-slurm, installed by
# tests/setup-python.sh): one core per run, runtime and memory per rule from the Snakefile's
# resources (derived from N and strain). Set your partition and account below, then
#   .venv/bin/snakemake -s workflow/Snakefile --configfile workflow/config/paper.yaml \
#       --profile workflow/profiles/slurm
executor: slurm
jobs: 200
latency-wait: 60
retries: 1               # a killed run is resumed from its recording, not restarted
default-resources:
  slurm_partition: "normal"
  slurm_account: ""
  cpus_per_task: 1
  runtime: 60
  mem_mb: 2000
