"""The time loop over a batch of scenarios: the numpy reference and the compiled backend."""
