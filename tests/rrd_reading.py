"""Reading a rerun recording (.rrd) back in tests, with rerun's own reader (rerun.chunk.RrdReader)."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np


class Recording:
    """The chunks of an .rrd by entity path, read with rerun.chunk.RrdReader."""

    def __init__(self, path: Path) -> None:
        from rerun.chunk import RrdReader

        reader = RrdReader(path)
        self.recordings = reader.recordings()
        self.blueprints = reader.blueprints()
        self.chunks = defaultdict(list)
        for chunk in reader.stream().collect().stream():
            self.chunks[chunk.entity_path].append(chunk)

    @property
    def entities(self) -> set[str]:
        return set(self.chunks)

    def rows(self, entity: str, component: str, index: str | None = None) -> tuple[np.ndarray | None, list]:
        """(index values in seconds or sequence numbers, sorted; cells) of ``component`` on ``entity``.

        index None: the static rows. Cells are python lists (one batch per row).
        """
        times, cells = [], []
        for chunk in self.chunks.get(entity, []):
            batch = chunk.to_record_batch()
            if component not in batch.schema.names:
                continue
            if index is None:
                if not chunk.is_static:
                    continue
                cells += batch.column(component).to_pylist()
                continue
            if index not in batch.schema.names:
                continue
            column = batch.column(index)
            if str(column.type).startswith("duration"):
                values = np.asarray(column.cast("int64").to_pylist(), dtype=float) * 1e-9
            else:
                values = np.asarray(column.to_pylist(), dtype=float)
            times += list(values)
            cells += batch.column(component).to_pylist()
        if index is None:
            return None, cells
        order = np.argsort(np.asarray(times), kind="stable")
        return np.asarray(times)[order], [cells[i] for i in order]
