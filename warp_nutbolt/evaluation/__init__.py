"""Evaluating controllers from the paper's start: trials, Table I, reports, recordings."""
