"""``navig8 campaign``: Monte Carlo flight campaigns over plant, sensor and wind distributions
(design.md §7.4)."""
