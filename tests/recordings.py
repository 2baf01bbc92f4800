"""Reading a .rrd recording back in tests (rerun.chunk.RrdReader), by entity path."""

from collections import defaultdict
from pathlib import Path

from rerun.chunk import RrdReader


class Recording:
    """What a .rrd file holds, by entity path: its record batches (time-indexed and static)."""

    def __init__(self, path: Path):
        self.reader = RrdReader(path)
        self.batches: dict[str, list] = defaultdict(list)
        self.static: dict[str, list] = defaultdict(list)
        for chunk in self.reader.stream():
            batches = self.static if chunk.is_static else self.batches
            batches[chunk.entity_path].append(chunk.to_record_batch())

    def column(self, entity: str, name: str) -> list:
        return [value for batch in self.batches[entity] if name in batch.schema.names
                for value in batch.column(name).to_pylist()]

    def static_column(self, entity: str, name: str) -> list:
        return [value for batch in self.static[entity] if name in batch.schema.names
                for value in batch.column(name).to_pylist()]

    def texts(self, entity: str) -> list[str]:
        """The text log's lines (an entry may hold several)."""
        texts = [text for row in self.column(entity, "TextLog:text") for text in row]
        return [line for text in texts for line in text.split("\n")]
