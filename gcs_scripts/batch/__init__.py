"""One execution layer for batches of in-process flights: jobs, backends, retries (design.md §7.3)."""
