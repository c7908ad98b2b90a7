"""The report's first stage: a work dir and the reports it continues read into one `Collected` object
(`collected.collect`); eval folders (`evals`), included reports (`included`). Nothing here computes a
rate or lays out a table."""
