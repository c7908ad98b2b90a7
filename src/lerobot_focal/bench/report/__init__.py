"""The benchmark's report side, in three stages that import only downward: `collect` (a work dir and
the reports it continues -> `Collected`), `analyse` (rates, intervals, tests, verdicts -> `Analysis`),
`render` (results.md, results.json, plots); `write.write_report` runs the three."""
