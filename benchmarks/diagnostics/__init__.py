"""One-off measurement scripts that the suites' ``NOTE.md`` files cite."""
