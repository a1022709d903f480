# Monte Carlo campaigns on dask.distributed (issue 11). Included by the main Makefile.
# Variables are passed to the shell single-quoted, unexpanded (the Makefile's `q`), so
# CAMPAIGN='x; echo INJECTED' is one (unknown) campaign name, never a command.
.PHONY: campaign campaign-status campaign-report bench-campaign campaigns

campaign: $(STAMP)  ## run (or resume) CAMPAIGN [RUNS=N] [SCHEDULER=addr] on Dask (no CAMPAIGN: list them); report in out/campaigns/CAMPAIGN/
	@$(if $(value CAMPAIGN),,echo "make campaign CAMPAIGN=NAME; the shipped campaigns:"; ls campaigns | sed -n 's/\.toml$$//p'; exit 0;) \
	$(PY) -m elsync campaign run $(call qv,CAMPAIGN) $(if $(value RUNS),--runs $(call qv,RUNS),) $(if $(value SCHEDULER),--scheduler $(call qv,SCHEDULER),)

campaign-status: $(STAMP)  ## runs stored / failed / passed of CAMPAIGN
	$(PY) -m elsync campaign status $(call qv,CAMPAIGN)

campaign-report: $(STAMP)  ## rewrite the report of CAMPAIGN from its stored runs
	$(PY) -m elsync campaign report $(call qv,CAMPAIGN)

campaigns:  ## list the shipped campaigns
	@ls campaigns | sed -n 's/\.toml$$//p'

bench-campaign: $(STAMP)  ## campaign runs/s with 1 and 2 workers, per-run overhead over bare simulate
	$(PY) benchmarks/bench_campaign.py --campaign paper_mu1_full
