"""A scenario: its configuration (`config`), the registry of the shipped
scenarios and their laws (`registry`, `laws`), the diagram (`builder`), the run
(`simulation`) and what it leaves (`results`)."""
