"""What an .rrd recording holds, read back with rerun's own chunk reader (`rerun.chunk.RrdReader`).

    python -m gmpp_data.viz.contents view.rrd        # entity paths, static components, rows per timeline

Used by the tests to check a view entity by entity; handy to see what a view logged without opening a viewer.
"""

from __future__ import annotations

import argparse
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from gmpp_data.errors import GmppError


@dataclass
class EntityContents:
    """static: component -> its instances (the last static value); rows: temporal rows, each a dict of its
    timeline values (sequence int, duration in s) and the components it sets, sorted by the first timeline."""

    static: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)

    def column(self, component: str, timeline: str | None = None) -> list[tuple]:
        """[(time, instances)] of the rows that set `component`; time on `timeline` (None: no time)."""
        return [(row.get(timeline) if timeline else None, row[component]) for row in self.rows if component in row]


@dataclass
class RecordingContents:
    """entities: path -> EntityContents; application_id; blueprints: number of blueprint stores."""

    application_id: str
    entities: dict
    blueprints: int

    def __getitem__(self, path: str) -> EntityContents:
        return self.entities[path]


def _times(column) -> list:
    """A timeline column as Python values: sequences as int, durations as seconds (float)."""
    import pyarrow as pa

    if pa.types.is_duration(column.type):
        scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[column.type.unit]
        return [None if v is None else v * scale for v in column.cast(pa.int64()).to_pylist()]
    return column.to_pylist()


def read_recording(path: Path) -> RecordingContents:
    """Every entity of the (first) recording in an .rrd, its static components and its temporal rows."""
    import rerun as rr

    path = Path(path)
    if not path.is_file():
        raise GmppError(f"{path}: recording not found")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # streamed files have no footer; the whole-file scan is fine
        reader = rr.chunk.RrdReader(path)
        recordings = reader.recordings()
        if not recordings:
            raise GmppError(f"{path}: no recording in the file")
        entities: dict[str, EntityContents] = {}
        for chunk in reader.stream(store=recordings[0]):
            entity = entities.setdefault(chunk.entity_path, EntityContents())
            batch = chunk.to_record_batch()
            timelines = [t for t in chunk.timeline_names if t in batch.schema.names]
            components = [name for name in batch.schema.names if ":" in name and not name.startswith("rerun.")]
            columns = {name: _times(batch.column(name)) for name in timelines}
            columns.update({name: batch.column(name).to_pylist() for name in components})
            for row in range(batch.num_rows):
                values = {name: columns[name][row] for name in components if columns[name][row] is not None}
                if chunk.is_static:
                    entity.static.update(values)
                else:
                    entity.rows.append({**{t: columns[t][row] for t in timelines}, **values})
    for entity in entities.values():
        if entity.rows:
            first = next(iter(entity.rows[0]))
            entity.rows.sort(key=lambda row: (row.get(first) is None, row.get(first)))
    return RecordingContents(recordings[0].application_id, entities, len(reader.blueprints()))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="List the entities of an .rrd recording.")
    parser.add_argument("rrd", type=Path)
    args = parser.parse_args(argv)
    try:
        contents = read_recording(args.rrd)
    except GmppError as error:
        raise SystemExit(f"error: {error}") from None
    print(f"{args.rrd}: application {contents.application_id}, {contents.blueprints} blueprint(s)")
    for path, entity in sorted(contents.entities.items()):
        timelines = sorted({t for row in entity.rows for t in row if ":" not in t})
        print(f"{path}: static {sorted(entity.static) or '-'}; {len(entity.rows)} rows on {', '.join(timelines) or '-'}")


if __name__ == "__main__":
    main()
