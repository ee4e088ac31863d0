"""Experiments across runs: sweeps of seeds and hyperparameters (:mod:`.sweep`, the sweep files
in ``sweeps/``), their aggregation (:mod:`.aggregate`) and the benchmarks (:mod:`.benchmarks`)."""
