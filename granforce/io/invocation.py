"""The arguments of the granforce command running in this process, which every output file
records (attribute ``command``). granforce.cli.app.main sets them: the tests call it in-process,
where sys.argv is pytest's. None: a library caller, whose sys.argv is used."""
from __future__ import annotations

ARGS: list[str] | None = None
