"""Batch comparison of redundancy-resolution methods: scenarios in, tables and plots out.

Modules: :mod:`~controller.compare.scenario` (YAML loading and validation),
:mod:`~controller.compare.random_suite` (seeded random problems and their LP / KKT oracles),
:mod:`~controller.compare.metrics` (per-sample records and aggregates),
:mod:`~controller.compare.runner` (runs every (scenario, method) pair, in parallel),
:mod:`~controller.compare.report` (console table, Markdown, CSV),
:mod:`~controller.compare.plots` (PNG figures) and :mod:`~controller.compare.cli` (``redctl compare``).
"""
