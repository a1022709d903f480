"""Monte Carlo campaigns on dask.distributed (issue 11): dispersed runs of a base scenario,
Parquet results that resume, a report with pass rates. See docs/campaigns.md."""
