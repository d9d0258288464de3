"""The `clapview` command line (SPEC section 11): `main` (the parser and the one line a
user's mistake becomes), `parsers` (a builder a command group), `options` (a type per kind
of value, a builder per option), `commands` and `lab` (what each command does)."""
