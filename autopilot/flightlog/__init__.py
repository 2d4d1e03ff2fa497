"""Flight logs: each armed flight as one ULog file (design.md §6.4)."""
