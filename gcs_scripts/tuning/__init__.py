"""``navig8 tune``: NSGA-II gain tuning on ITAE and ISE over in-process flights (design.md §7.2)."""
