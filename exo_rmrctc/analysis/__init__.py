"""Analysis of results: metrics, gain reports, robustness statistics, figures (matplotlib)."""
