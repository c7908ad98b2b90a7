"""The report's last stage: the collected results and their analysis laid out as results.md
(`markdown`, with `tables`, `protocol_tables` and `plots`) and results.json (`record`). Only formats."""
