# Local runs: `snakemake --profile workflow/profiles/local`.
cores: all
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true
